"""Outcomes that mean what they say (issue 26): the rule's edge cases, its agreement with the
trajectory, and 'failed' (a NaN or inf from a model or law) on every engine and in sweeps."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mjtraction.analysis.convergence import case_certificate, certificate_for, is_certified
from mjtraction.analysis.describing import FAR, outcome, outcome_arrays
from mjtraction.case import Case
from mjtraction.control.laws import PDController, SlipController
from mjtraction.engines import simulate, simulate_batch
from mjtraction.engines.recording import FAILED, RAN_AWAY, StreamSpec, stop_codes
from mjtraction.errors import SimulationError
from mjtraction.friction import Coulomb, SoftCoulomb
from mjtraction.params import PlantParams


# --------------------------------------------------------------------------- the two edge cases
def test_a_cart_far_down_a_grade_is_diverged():
    # `simulate --grade 30 --step 1` slides backwards (PD law (18) cannot hold a 30 % grade
    # with g·μmax = 1): it was "undecided" because the certificate, whose proof has no
    # grade in it, was applied to it. 6 s is enough to be far past the 1 m target.
    case = Case.from_specs(grade=30.0, x_r=1.0, duration=6.0, output_dt=0.05)
    assert case_certificate(case) is None  # the proof leaves the grade out
    traj = simulate(case)
    assert traj.x[-1] < -10.0  # the trajectory: more than 10 steps behind its start
    assert outcome(traj) == "diverged"


def test_a_run_sitting_at_its_target_is_converged():
    # soft Coulomb s = 20 s/m, law (22), c = 2: its certificate was vacuous (γε >= cK
    # tanh(sε) at every band the Lyapunov test passed), so no state, not even the target,
    # could be certified and the run stayed "undecided" however exactly it settled.
    case = Case.from_specs(
        friction="soft-coulomb:sharpness=20", controller="slip", c=2.0, x_r=47.5,
        duration=60.0, output_dt=0.05,
    )  # fmt: skip
    cert = certificate_for(case.plant, case.friction, case.controller, None, "analytic")
    assert cert is None  # none that can hold at the target: the window criterion decides
    traj = simulate(case)
    assert abs(traj.x[-1] - 47.5) < 1e-6  # at its target (the trajectory, not the label)
    assert outcome(traj) == "converged"


# --------------------------------------------------------------------------- the rule, as stated
@settings(max_examples=60, deadline=None)
@given(
    x_r=st.floats(-200.0, 200.0).filter(lambda v: abs(v) > 1e-3),
    amp=st.floats(1e-8, 1e4),
    rate=st.floats(-2.0, 2.0),
    omega=st.floats(0.0, 5.0),
)
def test_window_label_agrees_with_the_trace(x_r, amp, rate, omega):
    # e(t) = amp·e^{rate·t}·cos(ωt) in units of the initial error |x_r| (x0 = 0).
    t = np.linspace(0.0, 10.0, 501)
    e = amp * np.exp(rate * t) * np.cos(omega * t)
    x = x_r + abs(x_r) * e
    err = np.max(np.abs(e[t >= 8.0]))  # the final 20 % of the run, as the rule states
    got = str(outcome_arrays(t, x, x_r))
    if err <= 0.01 * (1 - 1e-9):  # margin: x is rebuilt from e in floating point
        assert got == "converged"
    elif err >= 1.0 * (1 + 1e-9):
        assert got == "diverged"  # never converged (nor undecided) when far away
    elif 0.01 * (1 + 1e-9) < err < 1.0 * (1 - 1e-9):
        assert got == "undecided"


@settings(max_examples=60, deadline=None)
@given(
    cert=st.booleans(),
    grow=st.booleans(),
    start=st.floats(1e-3, 1e6),
    factor=st.floats(0.5, 3.0),
)
def test_decisive_label_agrees_with_the_trace(cert, grow, start, factor):
    # The error goes geometrically from `start` (window start) to start·factor (end).
    t = np.linspace(0.0, 10.0, 501)
    e = np.where(t < 8.0, start, start * factor ** ((t - 8.0) / 2.0))
    x = 1.0 + e  # x_r = 1, x0 = 0: e0 = 1
    got = str(outcome_arrays(t, x, 1.0, certified=cert, growing=grow))
    low = min(start, start * factor)  # the window's smallest error
    if cert:
        assert got == "converged"
    elif grow or (low >= FAR * (1 + 1e-9) and factor >= 1.0):  # far and not coming back
        assert got == "diverged"
    elif low < FAR * (1 - 1e-9) or factor < 1.0:  # margins: x is rebuilt from e
        assert got == "undecided"


def test_failed_is_a_nan_trace_diverged_a_runaway():
    t = np.linspace(0.0, 1.0, 11)
    x = np.ones((3, 11))
    x[1, 5:] = np.nan
    x[2, 5:] = np.inf
    assert list(outcome_arrays(t, x, 1.0)) == ["converged", "failed", "failed"]
    assert list(outcome_arrays(t, x, 1.0, ran_away=[0, 1, 0])) == [
        "converged", "diverged", "failed",
    ]  # fmt: skip
    # the stop rule every engine applies: NaN/inf failed, a finite state past the bound ran away
    states = np.array([[0.0, 1.0], [np.nan, 0.0], [np.inf, 0.0], [2e8, 0.0], [-2e8, np.nan]])
    assert list(stop_codes(states, 1e8)) == [0, FAILED, FAILED, RAN_AWAY, FAILED]


@settings(max_examples=10, deadline=None)  # a certificate costs ~0.1-1 s (its γ)
@given(
    soft=st.booleans(),
    c=st.floats(1.0, 4.0),
    G2=st.floats(1.0, 6.0),
    G3=st.one_of(st.none(), st.floats(0.0, 40.0)),
    sharp=st.floats(5.0, 300.0),
)
def test_every_certificate_holds_at_its_target(soft, c, G2, G3, sharp):
    # Why a run at its target is converged: a certificate is issued only where it holds
    # at the target, and then (continuity, the strict margins) just next to it too.
    plant = PlantParams(c=c)
    law = PDController(G1=1.0, G2=G2) if G3 is None else SlipController(G1=1.0, G2=G2, G3=G3)
    fr = SoftCoulomb(level=1.0, sharpness=sharp) if soft else Coulomb(level=1.0)
    cert = certificate_for(plant, fr, law, None, "analytic")
    if cert is None:
        return
    for d in (0.0, 1e-9):
        assert is_certified(cert, 5.0, 5.0 + d, d, d), (cert, d)


# --------------------------------------------------------------------------- failed, everywhere
@dataclass(frozen=True)
class NaNBeyond(Coulomb):
    """Coulomb friction that returns NaN once |v_s| passes 0.05 m/s (a broken user model)."""

    name = "nan-beyond"

    def force(self, v_s, z=None, v=None, hold=None):
        a = super().force(v_s, z, v=v, hold=hold)
        return np.where(np.abs(v_s) > 0.05, np.nan, a)


BROKEN = Case(friction=NaNBeyond(), x_r=5.0, duration=1.0)  # slips past 0.05 m/s at once


@pytest.mark.parametrize("engine", ["analytic", "mujoco"])
def test_simulate_raises_naming_the_model_and_time(engine):
    with pytest.raises(SimulationError, match=r"friction model nan-beyond returned nan at t = "):
        simulate(BROKEN, engine)


@pytest.mark.parametrize("engine", ["analytic", "mujoco"])
def test_simulate_batch_says_failed_with_its_reason(engine):
    quiet = BROKEN.replace(x_r=0.0)  # no slip at all: the model stays finite
    r = simulate_batch([BROKEN, quiet], engine, metrics=StreamSpec())
    assert r.metrics is not None and r.failure is not None
    assert list(r.metrics["outcome"]) == ["failed", "converged"]
    assert r.failure[1] == "" and r.metrics["reason"][1] == ""
    assert r.metrics["reason"][0] == r.failure[0]
    assert r.failure[0].startswith("friction model nan-beyond returned nan at t = ")
    # the time: where the slip first passes 0.05 m/s, within the run's first 0.1 s
    t_fail = float(r.failure[0].split("t = ")[1].split(" s")[0])
    assert 0.0 < t_fail < 0.1
    assert not r.ran_away.any()


def test_a_sweep_reports_failed_cells_with_reasons(tmp_path):
    from mjtraction.studies.sweep import SerialExecutor, load_results, save_results, sweep

    ds = sweep(BROKEN, {"x_r": [0.0, 5.0]}, executor=SerialExecutor(), progress=False)
    assert list(ds["outcome"].values) == ["converged", "failed"]
    assert ds["reason"].values[0] == ""
    assert "friction model nan-beyond returned nan" in str(ds["reason"].values[1])
    for suffix in (".nc", ".csv"):  # the reason survives the files (CSV: '' is not NaN)
        back = load_results(save_results(ds, tmp_path / f"map{suffix}"))
        assert list(back["outcome"].values) == ["converged", "failed"]
        assert list(back["reason"].values) == list(ds["reason"].values)


def test_a_per_case_sweep_reports_failed_too():
    from mjtraction.studies.sweep import SerialExecutor, sweep

    ds = sweep(
        BROKEN, {"x_r": [0.0, 5.0]}, engine="analytic-per-case", executor=SerialExecutor(),
        progress=False,
    )  # fmt: skip
    assert list(ds["outcome"].values) == ["converged", "failed"]
    assert "friction model nan-beyond returned nan" in str(ds["reason"].values[1])


def test_compiled_analytic_step_tells_nan_from_runaway():
    # The numba ROS2 loop's stop code, next to its bound test: 2 for NaN, 1 past the bound.
    from mjtraction.closedloop import ClosedLoop
    from mjtraction.engines import analytic_compiled

    loop = ClosedLoop.of_cases([Case(x_r=1.0), Case(x_r=1.0), Case(x_r=1.0)])
    fn, args = analytic_compiled.build(loop, 3)
    y = loop.y0(3)
    y[1, 1] = math.nan  # a NaN speed: failed
    y[2, 0] = 50.0  # past the bound below (finite): ran away
    bad = np.zeros(3, dtype=np.int8)
    fn(*args, y, np.ones(3, dtype=bool), bad, np.zeros(3), 0.0025, 4, 10.0)
    assert list(bad) == [0, FAILED, RAN_AWAY]


@dataclass(frozen=True)
class InfBeyond(PDController):
    """Law (18) that returns inf once x passes 0.5 m (a broken user law)."""

    name = "inf-beyond"

    def law(self, x_r, x, v, v_s):
        return np.where(np.asarray(x) > 0.5, np.inf, super().law(x_r, x, v, v_s))


@pytest.mark.parametrize("control_dt", [None, 0.01])
def test_a_law_returning_inf_fails_at_once_naming_it(control_dt):
    # Per case, LSODA used to retry ever smaller steps on the inf rate for minutes (on main
    # as well); now the first non-finite rate from a finite state ends the run.
    case = Case(controller=InfBeyond(), x_r=1.0, duration=2.0, control_dt=control_dt)
    with pytest.raises(SimulationError, match=r"control law inf-beyond returned inf at t = 1\.4"):
        simulate(case)
    r = simulate_batch([case], metrics=StreamSpec())
    assert r.metrics is not None and list(r.metrics["outcome"]) == ["failed"]
    # x passes 0.5 m near t = 1.43 s (measured: 1.440 per case, 1.435 batched, 1.43 sampled)
    assert str(r.failure[0]).startswith("control law inf-beyond returned inf at t = 1.4")


def test_a_gain_too_small_for_a_decay_rate_gets_no_certificate():
    # G1 = 2e-282: the rolling loop's slow eigenvalue -G1/G2 underflows to 0, so it has no
    # decay rate to scan its impulse response over; it gets no certificate (the window
    # criterion judges it) instead of a ZeroDivisionError (found by the CLI fuzz: video).
    import math

    from mjtraction.analysis.convergence import _drive_gain

    assert _drive_gain(1.0, 2.071069986202053e-282, 1.414, 0.0) == math.inf
    assert math.isfinite(_drive_gain(1.0, 1.0, 1.414, 0.0))  # the paper's gains: a γ
