"""The LuGre tyre model's steady state (mjtraction.friction.LuGreTyre, issue 24 item 3):
its closed form against a brute-force solve of the distributed model's patch ODE, its
limits, a launch on the analytic engine against a stiff Radau solve of the plant, and the
same launch on MuJoCo's injected engine."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from mjtraction import Case, PlantParams, TorqueController, simulate
from mjtraction.friction import LuGreTyre
from mjtraction.specstrings import make_friction

TYRE = LuGreTyre()


def _g(m: LuGreTyre, v_r: float) -> float:
    return m.mu_c + (m.mu_s - m.mu_c) * math.exp(-((abs(v_r) / m.v_stribeck) ** m.alpha))


def _patch_solve(m: LuGreTyre, v_r: float, rim: float) -> float:
    """F/F_n of the distributed model in steady state, by brute force: integrate the
    bristle ODE |ω r| dz/dζ = v_r − σ0 |v_r| z / g(v_r) along the patch from z(0) = 0
    (Radau), then average σ0 z + σ2 v_r over it (adaptive quadrature). Independent of the
    closed form under test."""
    g = _g(m, v_r)

    def rhs(_zeta, z):
        return [(v_r - m.sigma0 * abs(v_r) * z[0] / g) / rim]

    sol = solve_ivp(rhs, (0.0, m.patch), [0.0], method="Radau", rtol=1e-12, atol=1e-15,
                    dense_output=True)  # fmt: skip
    mean_z = quad(lambda zeta: sol.sol(zeta)[0], 0.0, m.patch, epsabs=1e-15, epsrel=1e-12)[0]
    return m.sigma0 * mean_z / m.patch + m.sigma2 * v_r


@pytest.mark.parametrize(
    ("v_r", "rim"), [(0.05, 20.0), (1.0, 19.0), (-2.0, 18.0), (5.0, 25.0), (-10.0, 10.0)]
)
def test_the_closed_form_is_the_distributed_models_steady_state(v_r, rim):
    # Radau's rtol 1e-12 and the quadrature's 1e-12: agreement to 1e-9 relative (measured
    # ~1e-12); the issue asks 1e-3.
    assert TYRE.mu(v_r, rim) == pytest.approx(_patch_solve(TYRE, v_r, rim), rel=1e-9)


def test_limits_locked_wheel_and_small_slip():
    m = TYRE
    # A locked wheel (ω = 0) slides on the whole patch: μ → g(v_r) + σ2 v_r as x → ∞; the
    # rim speed's floor v_min keeps x = σ0 |v_r| L / (g v_min) finite, which leaves the
    # patch's entry length, a fraction ≈ 1/x (0.8 % at 1 m/s), still deflecting.
    for v_r in (-1.0, -10.0, -30.0):
        g = _g(m, v_r)
        x = m.sigma0 * abs(v_r) * m.patch / (g * m.v_min)
        full = -(g + m.sigma2 * abs(v_r))
        assert m.mu(v_r, 0.0) == pytest.approx(full + g / x, rel=1e-12)  # e^{−x} < 1e-50
        assert m.mu(v_r, 0.0) == m.mu(v_r, m.v_min)
    # Near zero slip the brush model's stiffness: μ ≈ (σ0 L / 2) λ + σ2 v_r, λ = v_r/|ωr|;
    # the next term of Φ(x) = x/2 − x²/6 is relative x/3, x = σ0 L λ/g ≈ 1.1e-4 here.
    rim, lam = 20.0, 1e-5
    expected = m.sigma0 * m.patch / 2 * lam + m.sigma2 * lam * rim
    assert m.mu(lam * rim, rim) == pytest.approx(expected, rel=1e-4)
    assert m.mu(0.0, rim) == 0.0
    # odd in the slip, bounded by the peak
    assert m.mu(-1.0, 20.0) == -m.mu(1.0, 20.0)
    s = np.linspace(-60, 60, 241)
    a = LuGreTyre(level=8.0).force(s, v=np.full_like(s, 20.0))
    assert np.all(np.abs(a) <= LuGreTyre(level=8.0).peak)


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="mu_c must be <= mu_s"):
        LuGreTyre(mu_c=1.0, mu_s=0.9)
    with pytest.raises(ValueError, match="patch"):
        LuGreTyre(patch=0.0)


def _launch(u: float = 12.0, duration: float = 2.0) -> Case:
    g_mu = 9.81 * 0.9  # level = g μs
    return Case(
        plant=PlantParams(g_mu_max=g_mu, c=2.0),
        friction=make_friction("lugre-tyre", g_mu),
        controller=TorqueController(u=u),
        output_dt=1e-3,
        duration=duration,
    )


def test_a_launch_on_the_analytic_engine_matches_a_stiff_radau_solve():
    # The plant of the paper with this tyre: v̇ = a(v_s, v), v̇_s = u − c a, from rest,
    # u = 12 m/s² (beyond the road: the wheel spins up). Radau at rtol 1e-10 is the brute
    # force; the engine's own integrator (LSODA, rtol 1e-8) must agree to 1e-5 of the state.
    case = _launch()
    tr = simulate(case, "analytic")
    m, c, u = case.friction, case.plant.c, case.controller.u

    def rhs(_t, y):
        v, vs = y
        a = float(m.force(vs, v=v))
        return [a, u - c * a]

    ref = solve_ivp(rhs, (0.0, case.duration), [0.0, 0.0], method="Radau", rtol=1e-10,
                    atol=1e-12, t_eval=tr.t)  # fmt: skip
    assert tr.v_s[-1] > 1.0  # it spins
    np.testing.assert_allclose(tr.v, ref.y[0], atol=1e-5 * np.max(np.abs(ref.y[0])))
    np.testing.assert_allclose(tr.v_s, ref.y[1], atol=1e-5 * np.max(np.abs(ref.y[1])))


def test_the_launch_on_mujoco_injected_matches_the_analytic_engine():
    # MuJoCo's fixed 1 ms Euler step on the same launch: its error is O(dt) on a slip that
    # settles at rate c·∂a/∂v_s (≈ 1/(0.1 s) once the wheel spins): 1 % of the speed and
    # slip reached (measured below it).
    case = _launch(duration=1.0)
    an = simulate(case, "analytic")
    mj = simulate(case, "mujoco", contact="injected")
    assert mj.v[-1] == pytest.approx(an.v[-1], rel=0.01)
    assert mj.v_s[-1] == pytest.approx(an.v_s[-1], rel=0.01)
