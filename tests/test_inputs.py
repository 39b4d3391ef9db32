"""What each controller is handed behind production sensors (issue 22 item 1): the inputs
it declares, formed from the declared sensors only, never the true state.

References are independent of the code under test: the expected input sets are written
out by hand; the speed estimate a law must receive is the slope limit's closed form on a
scripted wheel (true speed held at 20 m/s while the wheel locks or spins).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mjtraction import Case
from mjtraction.closedloop import ClosedLoop
from mjtraction.control.devices import Sensors, encoders, signal_sources
from mjtraction.control.speed import SpeedEstimator
from mjtraction.specstrings import make_controller

T = 0.001  # control period [s]

# the default benchmark's controllers (mjtraction.studies.benchmark.CONTROLLERS)
BUILTINS = {
    "pd": "pd:G1=1,G2=1.414",
    "slip": "slip",
    "torque": "torque:u=8",
    "tcs": "tcs:request=8",
    "smc": "smc:request=8",
    "es": "es:request=8",
    "mpc": "mpc:request=8",
    "brake": "brake:u=30",
    "abs": "abs:capacity=30",
    "abs-rules": "abs-rules:capacity=30",
}
EST = "speed estimate (slope: wheel sensor)"
SLIP = "wheel sensor − v"
EXPECTED = {  # written out by hand: what each law needs, and where it can come from
    "pd": {"x": "odometry (∫ v)", "v": EST},
    "slip": {"x": "odometry (∫ v)", "v": EST, "v_s": SLIP},
    "torque": {},
    "brake": {},
    **{k: {"v": EST, "v_s": SLIP} for k in ("tcs", "smc", "es", "mpc", "abs", "abs-rules")},
}
TRUE_STATES = {"ground-speed sensor", "position sensor"}  # not fitted by encoders()


def loop_of(spec, sensors, estimator=None):
    case = Case.from_specs(
        friction="adhesion",
        c=2.0,
        controller=spec,
        x_r=1000.0 if spec.split(":")[0] in ("pd", "slip") else 0.0,
        duration=1.0,
        output_dt=T,
        control_dt=T,
        v0=20.0,
        sensors=sensors,
        estimator=estimator,
    )
    return ClosedLoop.of_cases([case], lanes=False)


@pytest.mark.parametrize("name", sorted(BUILTINS))
def test_each_builtin_receives_exactly_its_inputs_and_no_true_state(name, monkeypatch):
    spec = BUILTINS[name]
    cls = type(make_controller(spec))
    sources = signal_sources(encoders(), make_controller(spec))
    assert sources == EXPECTED[name]
    assert not TRUE_STATES & set(sources.values())
    seen: list[tuple] = []
    original = cls.update

    def spy(self, t, x_r, x, v, v_s, q, dt, **kw):
        seen.append((x, v, v_s))
        return original(self, t, x_r, x, v, v_s, q, dt, **kw)

    monkeypatch.setattr(cls, "update", spy)
    sensors = encoders(counts=0, noise=0.0, delay=0.0)  # exact wheel speed: closed forms
    loop = loop_of(spec, sensors)
    q, w = loop.q0(), loop.w0()
    braking = cls.actuator == "brake"
    slope = -50.0 if braking else 50.0  # the wheel locks / spins at 50 m/s²; v stays 20
    for k in range(20):
        v_s = slope * k * T
        _u, q, w, _ = loop.sample(k * T, 0.02 * k, 20.0, v_s, q, w)
    assert len(seen) == 20
    x, v, v_s = seen[-1]
    reads = EXPECTED[name].keys()
    for label, value in (("x", x), ("v", v), ("v_s", v_s)):
        if label not in reads:  # undeclared: NaN (v_s: 0, the loop's for a law without slip)
            assert math.isnan(value) or (label == "v_s" and value == 0.0), label
        else:
            assert math.isfinite(value), label
    if "v" in reads:  # the slope limit's closed form, not the true 20 m/s
        limit = -11.77 if braking else 4.905  # SpeedEstimator's nominal fall / rise
        assert v == pytest.approx(20.0 + limit * 19 * T, abs=1e-9)
        assert v != 20.0
    if "v_s" in reads:  # rim speed − the v above
        assert v_s == pytest.approx(20.0 + slope * 19 * T - v, abs=1e-9)
    if "x" in reads:  # odometry of the estimates before this sample, from 0
        est = [20.0 + (4.905 if not braking else -11.77) * j * T for j in range(19)]
        assert x == pytest.approx(T * sum(est), abs=1e-9)


def test_full_information_hands_the_truth_as_before():
    assert Sensors().ideal  # the default: nothing between the law and the state
    assert signal_sources(Sensors(), make_controller("tcs")) == {
        "v": "ground-speed sensor",
        "v_s": SLIP,
    }


@pytest.mark.parametrize(
    ("sensors", "spec", "match"),
    [
        (Sensors(wheel=False, ground_speed=False), "tcs", "reads v, v_s"),
        (Sensors(wheel=False), "slip", "reads v_s"),
        (Sensors(wheel=False, ground_speed=False, position=False), "pd", "reads v, x"),
    ],
)
def test_an_input_no_sensor_forms_is_refused_when_the_loop_is_built(sensors, spec, match):
    with pytest.raises(ValueError, match=match):
        loop_of(spec, sensors)


def test_a_law_that_reads_nothing_needs_no_sensor():
    bare = Sensors(wheel=False, ground_speed=False, position=False)
    loop = loop_of("brake:u=30", bare)
    u, *_ = loop.sample(0.0, 0.0, 20.0, 0.0, loop.q0(), loop.w0())
    assert u == 30.0


def test_speed_estimator_scalar_form_is_the_array_form():
    est = SpeedEstimator()
    rng = np.random.default_rng(3)
    w = 20.0 + np.cumsum(rng.normal(0.0, 0.05, 200))
    a = rng.normal(-3.0, 1.0, 200)
    for braking in (False, True):
        for acc in (None, a):
            q = est.initial_state(())
            prev = math.nan
            for k in range(200):
                a_k = None if acc is None else float(acc[k])
                got = float(est.update(w[k], a_k, q, 0.01, braking))
                prev = est.scalar_update(float(w[k]), a_k, prev, 0.01, braking)
                assert got == prev


def test_accelerometer_carries_the_estimate_through_a_lock():
    """Decelerating at 3 m/s² while the wheel locks: with the accelerometer the estimate
    is the truth to within the margin's drift, without it it falls at the nominal 1.2 g."""
    est = SpeedEstimator()
    for a_m, fall in ((-3.0, 3.0 + est.margin), (None, est.fall)):
        q = est.initial_state(())
        est.update(20.0, a_m, q, T, True)
        for _k in range(1, 101):
            est.update(0.0, a_m, q, T, True)  # the wheel is locked
        assert q[0] == pytest.approx(20.0 - fall * 100 * T, abs=1e-9)


def test_bad_sensor_flags_name_the_parameter():
    with pytest.raises(ValueError, match=r"sensors\.wheel must be a bool"):
        Sensors(wheel=2)
    with pytest.raises(ValueError, match=r"speed\.fall"):
        SpeedEstimator(fall=-1.0)


def test_a_scenario_declares_sensors_as_a_spec():
    from mjtraction.specstrings import SpecError, make_sensors

    assert make_sensors("encoders") == encoders()
    got = make_sensors("encoders:accelerometer=1,undriven=1,counts=2048")
    assert (got.accelerometer, got.ground_speed, got.position, got.counts) == (
        True,
        True,
        False,
        2048,
    )
    flags = make_sensors("ground_speed=0,position=0")
    assert not flags.ground_speed and not flags.position and not flags.ideal
    with pytest.raises(SpecError, match=r"unknown key.*foo.*allowed: counts"):
        make_sensors("encoders:foo=1")
