"""Batched analytic engine against the per-case SciPy engine (LSODA, rtol 1e-8)."""

import numpy as np
import pytest

from mjtraction import Case, simulate
from mjtraction.analysis.describing import outcome, outcome_arrays
from mjtraction.closedloop import ClosedLoop, structure_key
from mjtraction.engines.analytic_batch import _inverse, simulate_batch

# One case per friction model, both laws, the observer, saturation; each with its step.
SAMPLE = [
    dict(friction="coulomb", controller="pd", x_r=2.0),
    dict(friction="coulomb", controller="pd", x_r=6.0),  # diverges (Figure 6 regime)
    dict(friction="coulomb:stiction=1.3", controller="pd", x_r=1.0),
    dict(
        friction="soft-coulomb:sharpness=50",
        controller="slip",
        observer="soft-coulomb:scale=0.8,K2=1",
        x_r=20.0,
        u_max=10.0,
    ),
    dict(friction="lugre", controller="pd", x_r=1.5),
    dict(friction="friedland", controller="slip", x_r=10.0, u_max=10.0),
    dict(friction="hysteresis", controller="pd", x_r=1.5),
    dict(friction="reset-integrator", controller="slip", x_r=5.0, u_max=5.0),
    dict(friction="adhesion", controller="pd", x_r=1.0),
]


@pytest.fixture(scope="module")
def sample():
    cases = [Case.from_specs(duration=20.0, **s) for s in SAMPLE]
    return cases, [simulate(c) for c in cases], simulate_batch(cases)


@pytest.mark.slow
def test_same_outcome_as_per_case_engine(sample):
    cases, refs, batch = sample
    got = outcome_arrays(batch.t, batch.x, [c.x_r for c in cases])
    want = [outcome(r) for r in refs]
    assert list(got) == want
    assert "diverged" in want and "converged" in want  # the sample spans both


def test_trajectories_within_tolerance(sample):
    # Fixed 10 ms ROS2 steps: second order on smooth stretches, first order at the stick/slip
    # and saturation kinks and under-resolved at the LuGre bristle mode (316 rad/s), where
    # the error against LSODA was measured up to 1.5 % of the step; 2 % leaves room for
    # the platform's rounding, and is still far below the step-to-step differences a map
    # resolves. Diverging lanes are compared only while the reference stays small.
    cases, refs, batch = sample
    for i, (case, ref) in enumerate(zip(cases, refs, strict=True)):
        ok = np.abs(ref.x) < 10 * abs(case.x_r) if outcome(ref) == "diverged" else slice(None)
        err = np.max(np.abs(batch.x[i][ok] - ref.x[ok]))
        assert err <= 0.02 * abs(case.x_r), (case.friction.name, err)


@pytest.mark.slow
@pytest.mark.parametrize("i", [3, 6])  # soft Coulomb + observer; hysteresis
def test_error_shrinks_second_order(i):
    # ROS2 is second order: halving the step quarters the error on a smooth trajectory
    # (measured ratios 4.0 and 4.0; > 3 allows for the kink at the first saturation).
    case = Case.from_specs(duration=20.0, **SAMPLE[i])
    ref = simulate(case)
    errs = [np.max(np.abs(simulate_batch([case], max_step=h).x[0] - ref.x)) for h in (0.01, 0.005)]
    assert errs[0] / errs[1] > 3.0


def test_lanes_are_independent():
    # One group of lanes with different gains, steps and levels gives each lane the result
    # it gets alone: nothing couples the lanes (exact up to rounding).
    base = Case.from_specs(friction="soft-coulomb:sharpness=50", controller="slip", duration=5.0)
    cases = [
        base.replace(
            x_r=x, controller=base.controller.__class__(G2=g), friction=base.friction.with_level(a)
        )
        for x, g, a in [(1.0, 4.0, 1.0), (3.0, 2.0, 0.7), (10.0, 6.0, 1.3)]
    ]
    assert len({structure_key(c) for c in cases}) == 1
    together = simulate_batch(cases)
    for i, c in enumerate(cases):
        alone = simulate_batch([c])
        np.testing.assert_allclose(together.x[i], alone.x[0], rtol=1e-12, atol=1e-12)


@pytest.mark.slow
def test_mixed_structures_keep_order(sample):
    cases, _, batch = sample
    rev = simulate_batch(cases[::-1])
    np.testing.assert_allclose(rev.x[::-1], batch.x, rtol=1e-12, atol=1e-12)
    assert rev.cases == tuple(cases[::-1])


def test_runaway_lane_is_frozen_and_flagged():
    base = Case.from_specs(friction="coulomb", controller="pd", duration=30.0)
    cases = [base.replace(x_r=1.0), base.replace(x_r=8.0)]
    r = simulate_batch(cases, bound=50.0)
    assert np.isnan(r.runaway_time[0]) and np.isfinite(r.runaway_time[1])
    after = r.t >= r.runaway_time[1]  # the first NaN sample is at runaway_time
    assert np.all(np.isnan(r.x[1, after])) and np.all(np.isfinite(r.x[1, ~after]))
    assert r.failure is not None and list(r.failure) == ["", ""]  # ran away: not failed
    assert list(r.ran_away) == [False, True]
    # a NaN trace is "failed" unless marked as a runaway (issue 26)
    assert list(outcome_arrays(r.t, r.x, [1.0, 8.0], ran_away=r.ran_away)) == [
        "converged",
        "diverged",
    ]
    assert list(outcome_arrays(r.t, r.x, [1.0, 8.0])) == ["converged", "failed"]
    np.testing.assert_allclose(r.x[0], simulate_batch(cases[:1]).x[0], rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="lane 1 ran away"):
        r.trajectory(1)
    assert r.trajectory(0).x[-1] == pytest.approx(1.0, abs=1e-3)


def test_lane_models_match_per_case_rhs():
    # Stacked lane models give each lane the right-hand side of its own one-lane loop.
    cases = [
        Case.from_specs(
            friction="lugre", controller="slip", observer="soft-coulomb:scale=0.9", x_r=x, u_max=u
        )
        for x, u in [(1.0, 5.0), (4.0, 10.0)]
    ]
    lanes = ClosedLoop.of_cases(cases)
    rng = np.random.default_rng(0)
    y = rng.normal(size=(2, lanes.n_y)) * [1, 1, 0.1, 1e-6, 0.1]
    for i, c in enumerate(cases):
        one = ClosedLoop.of_cases([c]).rhs(0.0, y[i : i + 1])[0]
        np.testing.assert_allclose(lanes.rhs(0.0, y)[i], one, rtol=1e-13)


def test_inverse_closed_form():
    rng = np.random.default_rng(1)
    for k in (1, 2, 3, 4):
        a = rng.normal(size=(20, k, k)) + 3 * np.eye(k)
        np.testing.assert_allclose(_inverse(a), np.linalg.inv(a), rtol=1e-12, atol=1e-12)


def test_bad_batches_are_refused():
    a = Case.from_specs(duration=2.0)
    with pytest.raises(ValueError, match="duration, output_dt"):
        simulate_batch([a, a.replace(duration=3.0)])
    with pytest.raises(ValueError, match="max_step"):
        simulate_batch([a], max_step=0.0)
    with pytest.raises(ValueError, match="at least one"):
        simulate_batch([])
