"""A friction model, a sampled law with a state and an observer written OUTSIDE the package
run on all four engines (analytic per case and batched, MuJoCo per case and batched) with no
edit inside mjtraction, and the engines agree.

Nothing here uses mjtraction's internals: only the documented base classes and their
methods (FrictionModel.force/dz/advance/z0, Controller.update/initial_state,
Observer.estimate/w0/dw).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from mjtraction import Case, Controller, FrictionModel, PlantParams, simulate, simulate_batch
from mjtraction.observer import Observer

pytestmark = pytest.mark.slow  # long simulations or subprocesses: not in -m 'not slow'


@dataclass(frozen=True)
class LaggedTraction(FrictionModel):
    """Traction that follows level·tanh(v_s/eps) with a first-order lag: z' = (target − z)/tau.

    The state z is the traction itself [m/s²].
    """

    eps: float = 0.05
    tau: float = 0.05

    name: ClassVar[str] = "lagged"
    n_states: ClassVar[int] = 1

    def _target(self, v_s):
        return self.level * np.tanh(np.asarray(v_s, dtype=float) / self.eps)

    def force(self, v_s, z=None, *, v=None, hold=None):
        return np.asarray(z, dtype=float)[..., 0] + 0.0 * np.asarray(v_s, dtype=float)

    def dz(self, v_s, z):
        z = np.asarray(z, dtype=float)
        return ((self._target(v_s) - z[..., 0]) / self.tau)[..., None]

    def advance(self, v_s, z, dt):
        z = np.asarray(z, dtype=float)
        target = self._target(v_s)
        return (target + (z[..., 0] - target) * math.exp(-dt / self.tau))[..., None]


@dataclass(frozen=True)
class PIDPosition(Controller):
    """u = Kp e − Kd v + Ki ∫e, e = x_r − x; the integral is the law's state (sampled)."""

    Kp: float = 1.0
    Kd: float = 2.0
    Ki: float = 0.1
    u_max: float | None = None

    name: ClassVar[str] = "pid-position"
    n_states: ClassVar[int] = 1

    def update(self, t, x_r, x, v, v_s, q, dt):
        e = x_r - x
        integral = q[..., 0]
        u = self.Kp * e - self.Kd * v + self.Ki * integral
        return u, (integral + e * dt)[..., None]


@dataclass(frozen=True)
class LinearSlipObserver(Observer):
    """Eqs. (24)-(25) with a linear friction guess â = k v̂_s: v̂_s = K2 v + w,
    ẇ = −(c + K2) k v̂_s + u."""

    k: float = 20.0
    K2: float = 1.0
    c: float = 2.0

    def estimate(self, x, v, w):
        return self.K2 * v + w

    def w0(self, x, v):
        return -self.K2 * np.asarray(v, dtype=float)

    def dw(self, x, v, w, u):
        return -(self.c + self.K2) * self.k * self.estimate(x, v, w) + u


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
