"""A friction model, a sampled law with a state and an observer written OUTSIDE the package
run on all four engines (analytic per case and batched, MuJoCo per case and batched) with no
edit inside mjtraction, and the engines agree.

The three are in tests/own_models.py, which uses none of mjtraction's internals: only the
documented base classes and their methods (FrictionModel.force/dz/advance/z0,
Controller.update/initial_state, Observer.estimate/w0/dw).
"""

from __future__ import annotations

import numpy as np
import pytest
from own_models import LaggedTraction, LinearSlipObserver, PIDPosition

from mjtraction import Case, PlantParams, simulate, simulate_batch

pytestmark = pytest.mark.slow  # long simulations or subprocesses: not in -m 'not slow'


CONTROL_DT = 0.01


def _case(x_r: float = 1.0) -> Case:
    return Case(
        plant=PlantParams(c=2.0, g_mu_max=1.0),
        friction=LaggedTraction(level=1.0),
        controller=PIDPosition(u_max=3.0),
        observer=LinearSlipObserver(),
        x_r=x_r,
        duration=30.0,
        output_dt=CONTROL_DT,
        control_dt=CONTROL_DT,
    )


@pytest.fixture(scope="module")
def runs():
    cases = [_case(1.0), _case(2.0)]
    ref = [simulate(k) for k in cases]
    batch = simulate_batch(cases, max_step=1e-3)
    mj = [simulate(k, "mujoco") for k in cases]
    mj_batch = simulate_batch(cases, "mujoco", nthread=1)
    return cases, ref, batch, mj, mj_batch


def test_own_models_run_and_converge_on_the_reference(runs):
    cases, ref, *_ = runs
    for case, r in zip(cases, ref, strict=True):
        # The PI law settles on the step (its integral removes any offset); the integral
        # overshoots by about 20 % first and has decayed to under 1 % by 30 s.
        assert abs(r.x[-1] - case.x_r) < 0.02 * case.x_r
        assert np.all(np.isfinite(r.v_s_hat))
        assert np.max(np.abs(r.u)) <= 3.0  # the closed loop saturates the law


def test_batched_analytic_equals_per_case(runs):
    cases, ref, batch, *_ = runs
    for i, r in enumerate(ref):
        # ROS2 at 1 ms against LSODA (rtol 1e-8), the same sampled law and observer:
        # second-order error h²·max|x'''| ~ 1e-6·O(1) over the run; 1e-4 of the step.
        assert np.max(np.abs(batch.x[i] - r.x)) < 1e-4 * cases[i].x_r
        np.testing.assert_allclose(batch.v_s_hat[i], r.v_s_hat, atol=1e-4)


def test_mujoco_per_case_and_batched_agree_with_the_reference(runs):
    _, ref, _, mj, mj_batch = runs
    dt = 1e-3  # MuJoCo's physics step
    for i, r in enumerate(ref):
        # First-order Euler at 1 ms against the exact hold: about one physics step of lag,
        # dt·max|v| in x and dt·max|z'| in the traction (the state is the traction), with
        # max|z'| read off the reference's samples; x2 for the two effects adding
        # (measured: 42 % and 80 % of these bounds).
        tol_x = 2 * dt * np.max(np.abs(r.v))
        assert np.max(np.abs(mj[i].x - r.x)) < tol_x
        tol_f = 2 * dt * np.max(np.abs(np.diff(r.f))) / CONTROL_DT
        assert np.max(np.abs(mj[i].f - r.f)) < tol_f
        # The batched MuJoCo engine is the per-case one with qfrc_applied: rounding only.
        np.testing.assert_allclose(mj_batch.x[i], mj[i].x, rtol=0, atol=1e-11)
        np.testing.assert_allclose(mj_batch.u[i], mj[i].u, rtol=0, atol=1e-11)


def test_stateful_law_without_a_sample_period_is_refused():
    with pytest.raises(ValueError, match="control_dt"):
        _case().replace(control_dt=None)
