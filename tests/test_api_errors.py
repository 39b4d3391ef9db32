"""API errors that name the input (issue 25 item 3): contact settings as a mapping, the env's
arguments, a law whose state turns NaN, and model parameters no time step resolves."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from own_models import PIDPosition

from mjtraction import Case, simulate, simulate_batch
from mjtraction.engines.cartmodel import NativeContact
from mjtraction.errors import SimulationError
from mjtraction.friction import Coulomb, LuGre, SoftCoulomb


# ------------------------------------------------------------------ contact settings
def test_native_contact_settings_may_be_a_mapping():
    case = Case(duration=0.2)
    as_dict = simulate(case, "mujoco", contact="native", native={"impratio": 2})
    as_obj = simulate(case, "mujoco", contact="native", native=NativeContact(impratio=2))
    np.testing.assert_array_equal(as_dict.x, as_obj.x)  # the same model: the same run
    default = simulate(case, "mujoco", contact="native")
    assert not np.array_equal(default.x, as_obj.x)  # and the mapping was applied


@pytest.mark.parametrize(
    ("native", "error", "named"),
    [
        ({"impratioo": 2}, ValueError, "impratioo"),  # a field it does not have
        ({"impratio": -1}, ValueError, "impratio"),  # its own check
        (3, TypeError, "NativeContact"),  # neither the type nor a mapping
    ],
)
def test_bad_native_contact_settings_are_refused_naming_them(native, error, named):
    with pytest.raises(error, match=named):
        simulate(Case(duration=0.2), "mujoco", contact="native", native=native)


# ------------------------------------------------------------------ the env
@pytest.mark.parametrize(
    ("kwargs", "named"),
    [({"case": "x"}, "case"), ({"w_slip": "a"}, "w_slip"), ({"frame_skip": None}, "frame_skip")],
)
def test_the_env_refuses_arguments_of_the_wrong_type_naming_them(kwargs, named):
    pytest.importorskip("gymnasium")
    from mjtraction.env import TractionCartEnv

    with pytest.raises(TypeError, match=named):
        TractionCartEnv(**kwargs)


# ------------------------------------------------------------------ a law gone NaN
@dataclass(frozen=True)
class NaNAfterHalfSecond(PIDPosition):
    """A user's sampled law whose state turns NaN at t > 0.5 s."""

    def update(self, t, x_r, x, v, v_s, q, dt):
        u, q = super().update(t, x_r, x, v, v_s, q, dt)
        return u, q * math.nan if t > 0.5 else q


NAN_CASE = Case(controller=NaNAfterHalfSecond(u_max=3.0), duration=1.0, control_dt=0.01)


def test_a_law_whose_state_turns_nan_raises_naming_the_law_and_time():
    with pytest.raises(SimulationError, match=r"pid-position returned nan at t = 0\.5"):
        simulate(NAN_CASE)


def test_a_batched_lane_whose_law_turns_nan_fails_with_the_reason():
    from mjtraction.engines.recording import StreamSpec

    res = simulate_batch([NAN_CASE], metrics=StreamSpec(), trajectories=False)
    assert list(res.metrics["outcome"]) == ["failed"]  # not "undecided"
    assert "pid-position returned nan at t = 0.5" in res.failure[0]


# ------------------------------------------------------------------ unresolvable parameters
@pytest.mark.parametrize(
    ("friction", "named"),
    [
        (LuGre(sigma0=1e300), "lugre.sigma0"),
        (SoftCoulomb(sharpness=1e300), "soft-coulomb.sharpness"),
        (Coulomb(stick_rate=1e300), "coulomb.stick_rate"),
    ],
)
def test_parameters_no_time_step_resolves_are_refused_with_the_bound(friction, named):
    with pytest.raises(ValueError, match=rf"{named} = 1e\+300 .* must be <= ") as info:
        Case(friction=friction, duration=2.0)
    # the bound the message gives is where the time constant meets duration·2^-40: just
    # inside it is accepted, 10 % beyond is refused
    bound = float(str(info.value).rsplit("<= ", 1)[1])
    name = named.split(".")[1]
    ok = type(friction)(**{name: 0.99 * bound})
    Case(friction=ok, duration=2.0)
    with pytest.raises(ValueError, match=named):
        Case(friction=type(friction)(**{name: 1.1 * bound}), duration=2.0)


def test_the_defaults_are_far_inside_the_bound():
    for model in (Coulomb(), SoftCoulomb(), LuGre()):
        Case(friction=model, duration=1e6, output_dt=1.0)  # the longest run a case takes


def test_a_delay_line_too_long_is_refused_naming_the_delay(tmp_path, capsys):
    # found by scripts/fuzz_cli.py: delay=1e300 is 1e302 samples (an OverflowError
    # traceback while allocating the delay line)
    from mjtraction.cli import main

    out = tmp_path / "x.csv"
    argv = ["simulate", "--sensors", "delay=1e300", "--control-dt", "0.01", "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "sensors.delay = 1e+300 s is 1e+302 samples" in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize("cmd", [["simulate"], ["scenario", "run", "brake-wet"]])
def test_a_torque_table_of_one_number_is_refused_naming_it(cmd, tmp_path, capsys):
    # the issue's `scenario run brake-wet --controller torque:times=1` (TypeError: 'float'
    # object is not iterable): one number is a one-row table, which needs its values
    from mjtraction.cli import main

    out = tmp_path / ("x.json" if cmd[0] == "scenario" else "x.csv")
    assert main([*cmd, "--controller", "torque:times=1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "torque.times and values differ in length: 1 vs 0" in err
    assert not out.exists()
