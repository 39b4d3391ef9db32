"""Streaming metrics and early exit of the batched engines against full trajectories.

The streamed metrics are the running forms of mjtraction.closedloop.metrics /
analysis.outcome_arrays
with the same floating-point operations, so they must equal metrics_arrays on the full
trajectory of the same run exactly (NaN where it has NaN). Early exit must give the same
outcomes as the full-length run.
"""

import math

import numpy as np
import pytest

from mjtraction import Case, simulate
from mjtraction.analysis.convergence import _drive_gain, certificate_for, error_bound
from mjtraction.control.laws import PDController
from mjtraction.engines import simulate_batch
from mjtraction.engines.recording import METRICS, StreamSpec
from mjtraction.studies.sweep.chunks import metrics_arrays

# Every friction model, both laws, observer, saturation, a zero and a negative step, a
# sampled law, converging, undecided and diverging lanes.
VARIED = [
    dict(friction="coulomb", controller="pd", x_r=2.0),
    dict(friction="coulomb", controller="pd", x_r=6.0),  # diverges
    dict(friction="coulomb", controller="pd", x_r=-2.5),
    dict(friction="coulomb", controller="pd", x_r=0.0),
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


def _assert_same_metrics(res, want):
    for k in METRICS:
        a, b = np.asarray(res[k]), np.asarray(want[k])
        if k == "outcome":
            np.testing.assert_array_equal(a, b)
        else:  # bit-identical: the same operations on the same samples
            np.testing.assert_array_equal(a, b, err_msg=k)


def _check_engine(cases, engine, **options):
    both = simulate_batch(cases, engine, metrics=StreamSpec(), **options)
    x_r = np.array([k.x_r for k in cases])
    want = metrics_arrays(both.t, both.x, both.v_s, both.u, x_r)
    _assert_same_metrics(both.metrics, want)
    only = simulate_batch(cases, engine, metrics=StreamSpec(), trajectories=False, **options)
    assert only.x is None and only.v_s_hat is None
    _assert_same_metrics(only.metrics, want)
    return want


def test_analytic_streamed_metrics_equal_full_trajectory_metrics():
    cases = [Case.from_specs(duration=12.0, **s) for s in VARIED]
    want = _check_engine(cases, "analytic", bound=10.0)  # the 6 m and 20 m steps run away
    assert set(want["outcome"]) == {"converged", "diverged", "undecided"}
    assert np.isnan(want["settling_time"]).any() and np.isfinite(want["settling_time"]).any()
    assert (want["overshoot"] > 0).any() and np.isnan(want["final_error"]).sum() == 2
    sampled = [k.replace(control_dt=0.05) for k in cases[:3]]  # a sampled law, held u
    _check_engine(sampled, "analytic")


def test_mujoco_streamed_metrics_equal_full_trajectory_metrics():
    cases = [Case.from_specs(duration=3.0, output_dt=0.002, **s) for s in VARIED[:7]]
    want = _check_engine(cases, "mujoco", physics_dt=0.002, bound=3.0)
    assert np.isnan(want["final_error"]).sum() == 2  # two lanes run past the bound
    assert np.isfinite(want["final_error"]).sum() >= 5


def _boundary_grid(duration):
    # Law (18) on Coulomb friction across the critical step (about 3.3 m at G2 = 1.414)
    # for four damping values; fine steps near each boundary put converged, undecided and
    # diverged lanes side by side.
    base = Case.from_specs(friction="coulomb", controller="pd", duration=duration)
    return [
        base.replace(x_r=float(x), controller=PDController(G1=1.0, G2=g))
        for g in (0.8, 1.414, 2.5, 4.0)
        for x in np.concatenate([np.linspace(0.5, 8.0, 16), np.linspace(2.8, 3.6, 9)])
    ]


def test_early_exit_gives_the_full_length_outcomes_analytic():
    cases = _boundary_grid(30.0)
    full_run = simulate_batch(cases, metrics=StreamSpec())
    ee_run = simulate_batch(cases, metrics=StreamSpec(early_exit=True))
    full, ee = full_run.metrics, ee_run.metrics
    np.testing.assert_array_equal(ee["outcome"], full["outcome"])
    assert set(full["outcome"]) == {"converged", "diverged", "undecided"}
    exited = np.isfinite(ee["exit_time"])
    conv = exited & (ee["outcome"] == "converged")
    assert conv.sum() >= 20 and (exited & (ee["outcome"] == "diverged")).sum() >= 20
    assert np.all(ee["exit_time"][exited] < 30.0)
    # a converged exit decides the settling time; the rest of a lane is NaN once exited
    np.testing.assert_array_equal(ee["settling_time"][conv], full["settling_time"][conv])
    assert np.all(np.isnan(ee["final_error"][exited]))
    np.testing.assert_array_equal(ee["final_error"][~exited], full["final_error"][~exited])
    # the lanes left stepping (after the arrays were compacted) are the same lanes; an
    # exited lane's trajectory ends at its exit
    assert (~exited).sum() >= 1
    np.testing.assert_array_equal(ee_run.x[~exited], full_run.x[~exited])
    for i in np.flatnonzero(exited):
        before = ee_run.t <= ee["exit_time"][i]
        np.testing.assert_array_equal(ee_run.v_s[i][before], full_run.v_s[i][before])
        assert np.all(np.isnan(ee_run.v_s[i][~before]))


def test_early_exit_gives_the_full_length_outcomes_mujoco():
    # around the critical step (3.0 converges, 3.3 does not on this cart in 20 s)
    base = Case.from_specs(friction="coulomb", controller="pd", duration=20.0, output_dt=0.01)
    cases = [base.replace(x_r=float(x)) for x in (1.0, 3.0, 3.3, 3.6, 6.0, 8.0)]
    opts = dict(physics_dt=0.002)
    full = simulate_batch(cases, "mujoco", metrics=StreamSpec(), **opts).metrics
    ee = simulate_batch(cases, "mujoco", metrics=StreamSpec(early_exit=True), **opts).metrics
    np.testing.assert_array_equal(ee["outcome"], full["outcome"])
    assert "diverged" in full["outcome"] and "converged" in full["outcome"]
    exited = np.isfinite(ee["exit_time"])
    assert exited.any() and set(ee["outcome"][exited]) == {"diverged"}  # no MuJoCo certificate


def test_error_gain_is_the_l1_norm_of_the_impulse_response():
    # e's response to v_s through (e, w)' = A (e, w) + b v_s, b = (−1/c, (G2/c − G3)/c);
    # trapezoid on 4e-4 s over 80 s (40+ time constants): agreement to 1e-6.
    from scipy.linalg import expm

    for c, G1, G2, G3 in ((1.0, 1.0, 1.414, 0.0), (1.7, 1.3, 4.0, 25.0)):
        M = np.array([[0.0, 1.0], [-G1 / c, -G2 / c]])
        b = np.array([-1.0 / c, (G2 / c - G3) / c])
        h, step, y = [], expm(M * 4e-4), b
        for _ in range(200_000):
            h.append(abs(y[0]))
            y = step @ y
        assert _drive_gain(c, G1, G2, G3, "e") == pytest.approx(np.trapezoid(h, dx=4e-4), rel=1e-6)


@pytest.mark.parametrize("friction", ["coulomb", "soft-coulomb:sharpness=20"])
def test_error_bound_holds_on_the_per_case_engine(friction):
    # Soundness against the independent per-case LSODA run: wherever the bound is finite
    # at a sample, no later |x − x_r| of that run exceeds it (LSODA's own error, rtol
    # 1e-8 on O(1) signals, is covered by 1e-6).
    n_finite = 0
    for x_r in (1.0, 2.5, 3.2):
        case = Case.from_specs(friction=friction, controller="pd", x_r=x_r, duration=25.0)
        tr = simulate(case)
        cert = certificate_for(case.plant, case.friction, case.controller, None, "analytic")
        bound = error_bound(cert, x_r, tr.x, tr.v, tr.v_s)
        future = np.maximum.accumulate(np.abs(tr.x - x_r)[::-1])[::-1]
        ok = np.isfinite(bound)
        assert np.all(future[ok] <= bound[ok] + 1e-6)
        n_finite += ok.sum()
        assert not ok[0] or x_r == 0  # at rest before the step: far from x_r
    assert n_finite > 100


def test_bad_requests_are_refused():
    case = Case.from_specs(duration=0.1)
    with pytest.raises(ValueError, match="nothing to compute"):
        simulate_batch([case], trajectories=False)
    with pytest.raises(ValueError, match="StreamSpec"):
        simulate_batch([case], metrics={"tol": 0.01})
    for bad in (dict(window=0.0), dict(tol=-1.0), dict(band=1.0), dict(check_every=math.nan)):
        with pytest.raises(ValueError, match=next(iter(bad))):
            StreamSpec(**bad)
    r = simulate_batch([case], metrics=StreamSpec(), trajectories=False)
    with pytest.raises(ValueError, match="metrics only"):
        r.trajectory(0)
