"""The batched analytic engine's compiled ROS2 step against its NumPy step and LSODA.

The compiled step (mjtraction.engines.analytic_compiled) performs the NumPy step's
floating-point operations in the same order on the same scalar kernels, so every signal,
runaway time and streamed metric must be bit-identical (assert_array_equal, NaN = NaN);
a compiled path that rounded differently anywhere would fail here.
"""

import numpy as np
import pytest
from own_models import LaggedTraction, LinearSlipObserver, PIDPosition

from mjtraction import Case, simulate
from mjtraction.analysis.describing import outcome_arrays
from mjtraction.closedloop import ClosedLoop
from mjtraction.control.laws import PDController
from mjtraction.engines import analytic_compiled
from mjtraction.engines.analytic_batch import simulate_batch
from mjtraction.engines.batching import SIGNALS
from mjtraction.engines.recording import METRICS, StreamSpec
from mjtraction.errors import SimulationError
from mjtraction.friction import FRICTION_MODELS
from mjtraction.road import Road

OBSERVERS = (None, "soft-coulomb:scale=0.8,K2=1", "coulomb:scale=0.9")


def _lanes(friction, law, observer, **extra):
    """Lanes that converge, saturate and run away (bound below is small), per-lane u_max."""
    return [
        Case.from_specs(
            friction=friction,
            controller=law,
            observer=observer,
            x_r=x,
            u_max=um,
            duration=4.0,
            output_dt=0.01,
            **extra,
        )
        for x, um in ((1.0, None), (-2.0, 3.0), (6.0, None), (12.0, 10.0))
    ]


def _assert_same(a, b):
    for k in SIGNALS:
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
    np.testing.assert_array_equal(a.runaway_time, b.runaway_time)
    if a.metrics is not None:
        for k in (*METRICS, "exit_time"):
            np.testing.assert_array_equal(a.metrics[k], b.metrics[k], err_msg=k)


@pytest.mark.parametrize("observer", OBSERVERS)
@pytest.mark.parametrize("law", ["pd", "slip"])
@pytest.mark.parametrize("friction", sorted(FRICTION_MODELS))
def test_compiled_step_is_bit_identical(friction, law, observer):
    cases = _lanes(friction, law, observer)
    loop = ClosedLoop.of_cases(cases)
    assert analytic_compiled.why_not(loop) is None  # every built-in piece compiles
    # bound 20 m: the x_r = 12 lanes (and some 6 m ones) run away inside the run
    opts = dict(max_step=0.005, bound=20.0)
    _assert_same(
        simulate_batch(cases, compiled=True, **opts), simulate_batch(cases, compiled=False, **opts)
    )
    spec = StreamSpec(early_exit=True, check_every=0.25)
    fast = simulate_batch(cases, compiled=True, metrics=spec, trajectories=False, **opts)
    slow = simulate_batch(cases, compiled=False, metrics=spec, trajectories=False, **opts)
    _assert_same(fast, slow)


@pytest.mark.parametrize("observer", OBSERVERS)
def test_compiled_sampled_law_is_bit_identical(observer):
    """control_dt: u held between samples (sampled in Python), 4 steps per sample."""
    cases = _lanes("lugre", "slip", observer, control_dt=0.02)
    opts = dict(max_step=0.005, bound=20.0, metrics=StreamSpec())
    _assert_same(
        simulate_batch(cases, compiled=True, **opts), simulate_batch(cases, compiled=False, **opts)
    )


@pytest.mark.parametrize("law", ["tcs:request=2", "smc:request=2,level=9.81"])
def test_sampled_law_behind_production_sensors_is_bit_identical(law):
    """Sensors and an actuator act in the sample, which a sampled law takes in NumPy: the
    compiled stepper integrates with the held u, bit for bit."""
    from mjtraction.control.devices import Actuator, encoders

    cases = [
        case.replace(sensors=encoders(counts=2000, delay=0.02, seed=i), actuator=Actuator(lag=0.01))
        for i, case in enumerate(_lanes("burckhardt", law, None, control_dt=0.01))
        if i < 3
    ]
    loop = ClosedLoop.of_cases(cases[:1])
    assert loop.devices and analytic_compiled.why_not(loop) is None
    for group in (cases[:1], cases):  # a batch of one samples on floats, lanes in NumPy
        opts = dict(max_step=0.0025, bound=20.0, metrics=StreamSpec())
        fast, slow = (simulate_batch(group, compiled=c, **opts) for c in (True, False))
        assert fast.path == "compiled" and slow.path == "python"
        _assert_same(fast, slow)
        assert np.ptp(np.asarray(fast.u)) > 0.0  # the law acted


# ClosedLoop.forces' extended branch on the stepper: a road's friction profile, a grade, drag,
# a brake (from a rolling start). Rolling resistance stays on the NumPy step (NumPy's tanh on
# lanes is not libm's to the last bit), which the last case checks.
EXTENDED = {
    "patch-grade-drag": dict(
        controller="tcs:request=2", road="patch:start=0.5,length=1,scale=0.5", grade=6.0, drag=0.02
    ),
    "table": dict(
        controller="slip",
        u_max=8.0,
        road=Road(kind="table", table=((0.0, 2.0, 4.0), (1.0, 0.3, 1.0))),
    ),
    "brake": dict(controller="abs:capacity=15", v0=6.0, friction="burckhardt"),
    "brake-locked": dict(controller="brake:u=15", v0=6.0, road="step:at=1,scale=0.4"),
}


@pytest.mark.parametrize("name", EXTENDED)
def test_sampled_law_on_a_road_or_braking_is_bit_identical(name):
    kw = {"friction": "adhesion", "duration": 2.0, "output_dt": 0.01, "control_dt": 0.01,
          **EXTENDED[name]}  # fmt: skip
    cases = [Case.from_specs(**{**kw, "x_r": x}) for x in (2.0, 5.0)]
    loop = ClosedLoop.of_cases(cases)
    assert loop.extended and analytic_compiled.why_not(loop) is None
    opts = dict(max_step=0.0025, bound=50.0, metrics=StreamSpec())
    fast, slow = (simulate_batch(cases, compiled=c, **opts) for c in (True, False))
    assert fast.path == "compiled" and slow.path == "python"
    _assert_same(fast, slow)
    v = np.asarray(fast.v)
    assert np.ptp(v) > 0.5  # it moved, or it braked


def test_rolling_resistance_keeps_the_numpy_step():
    case = Case.from_specs(friction="adhesion", controller="tcs", control_dt=0.01, rolling=0.01)
    loop = ClosedLoop.of_cases([case])
    assert "rolling resistance" in (analytic_compiled.why_not(loop) or "")


def test_default_is_compiled_and_user_models_take_numpy_path():
    builtin = ClosedLoop.of_cases(_lanes("coulomb", "pd", None))
    assert analytic_compiled.why_not(builtin) is None
    own = [
        Case.from_specs(friction=LaggedTraction(), controller="pd", x_r=1.0, duration=1.0),
        Case.from_specs(controller="slip", x_r=1.0, duration=1.0).replace(
            observer=LinearSlipObserver()
        ),
        Case.from_specs(
            controller=PIDPosition(), x_r=1.0, duration=1.0, control_dt=0.01
        ),  # sampled: any law compiles (u is held), the friction is built in
    ]
    reasons = [analytic_compiled.why_not(ClosedLoop.of_cases([k])) for k in own]
    assert "LaggedTraction" in reasons[0]
    assert "LinearSlipObserver" in reasons[1]
    assert reasons[2] is None
    with pytest.raises(ValueError, match=r"compiled=True.*LaggedTraction"):
        simulate_batch([own[0]], compiled=True)
    with pytest.raises(ValueError, match="compiled must be"):
        simulate_batch([own[0]], compiled="yes")
    r = simulate_batch([own[0]])  # None: the NumPy path, no error
    assert np.isfinite(r.x).all()


@pytest.mark.slow
def test_outcomes_equal_lsoda_across_the_boundary():
    """At the default step the batched outcomes are per-case LSODA's on the six cases of the
    benchmark's grid (scripts/bench_sweep.py: G2 = 0.5 + 3.5 i/24, x_r = 0.5 + 7.5 j/39)
    that the 10 ms step flipped, all next to the critical step, and their grid neighbours
    in x_r (undecided, converged and diverged side by side)."""
    g2 = np.linspace(0.5, 4.0, 25)
    xr = np.linspace(0.5, 8.0, 40)
    flipped = [(13, 22), (17, 27), (19, 30), (22, 34), (22, 35), (24, 35)]
    base = Case.from_specs(friction="coulomb", controller="pd", duration=30.0)
    cases = [
        base.replace(x_r=float(xr[j + d]), controller=PDController(G2=float(g2[i])))
        for i, j in flipped
        for d in (-1, 0, 1)
    ]
    res = simulate_batch(cases)
    x_r = np.array([k.x_r for k in cases])
    ref = np.full_like(res.x, np.nan)
    for n, k in enumerate(cases):
        try:
            ref[n] = simulate(k).x
        except SimulationError:
            pass
    o_ref = outcome_arrays(base.t, ref, x_r)
    assert len(set(o_ref)) == 3  # the sample does straddle the boundary
    np.testing.assert_array_equal(outcome_arrays(res.t, res.x, x_r), o_ref)
    with_10ms = outcome_arrays(res.t, simulate_batch(cases, max_step=0.01).x, x_r)
    assert (with_10ms[1::3] != o_ref[1::3]).all()  # the flips this default removes
