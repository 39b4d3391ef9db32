"""Friction models: each one's defining properties (section 2 of the paper)."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mjtraction.friction import (
    FRICTION_MODELS,
    Adhesion,
    Coulomb,
    FriedlandHysteresis,
    Hysteresis,
    LuGre,
    LuGreServo,
    ResetIntegrator,
    SoftCoulomb,
)

V = np.linspace(-3, 3, 601)


def _force(model, v_s, z=None, hold=0.0, v=1.0):
    return model.force(v_s, z, v=v, hold=hold)


def test_soft_coulomb_tends_to_coulomb():
    delta = 0.05
    mask = np.abs(V) > delta
    errors = []
    for s in (10.0, 100.0, 1000.0):
        err = np.max(
            np.abs(SoftCoulomb(level=2.0, sharpness=s).force(V[mask]) - 2 * np.sign(V[mask]))
        )
        # |tanh(x) − sgn(x)| <= 2 e^{−2|x|}: the closed-form bound away from zero.
        assert err <= 2 * 2.0 * np.exp(-2 * s * delta) + 1e-15
        errors.append(err)
    assert errors[0] > errors[1] > errors[2]


def test_coulomb_sticks_below_stiction_and_breaks_away_above():
    m = Coulomb(level=1.0, stiction=1.5)
    hold = np.array([-1.4, -0.3, 0.0, 0.9, 1.49])
    # At v_s = 0 the traction is exactly what holds the slip: rolling without slipping.
    np.testing.assert_array_equal(m.force(np.zeros(5), hold=hold), hold)
    np.testing.assert_array_equal(m.force(np.zeros(2), hold=np.array([2.0, -7.0])), [1.5, -1.5])
    # Sliding: K sgn(v_s) whatever the load.
    np.testing.assert_array_equal(
        m.force(np.array([0.5, -0.5]), hold=np.array([9.0, 9.0])), [1.0, -1.0]
    )


def test_coulomb_needs_hold():
    with pytest.raises(ValueError, match="hold"):
        Coulomb().force(0.0)


def test_hysteresis_branches_differ_on_rising_and_falling_slip():
    m = Hysteresis(level=1.0, breakaway=0.5, v_peak=0.1)
    v_s = np.array([0.02, 0.05, 0.3])  # the branches meet only at v_peak = 0.1
    lo, hi = m.branches(v_s)
    rising = m.force(v_s, hold=np.full(3, 10.0))  # slip accelerating: hold above the branch
    falling = m.force(v_s, hold=np.full(3, -10.0))
    np.testing.assert_allclose(rising, hi, rtol=1e-15)
    np.testing.assert_allclose(falling, lo, rtol=1e-15)
    assert np.all(rising > falling)
    # The lower branch peaks away from zero slip, at v_peak, with the level.
    s = np.linspace(1e-4, 1.0, 100001)
    lo_s, _ = m.branches(s)
    assert s[np.argmax(lo_s)] == pytest.approx(0.1, abs=1e-4)
    assert lo_s.max() == pytest.approx(1.0, rel=1e-8)
    # The upper branch supports rolling without slipping: breakaway·level at zero slip.
    assert m.branches(0.0)[1] == pytest.approx(0.5)
    # Mirror symmetry.
    np.testing.assert_allclose(m.force(-v_s, hold=np.full(3, -10.0)), -rising, rtol=1e-15)


def test_adhesion_peak_near_rho_02_and_finite_at_rest():
    m = Adhesion(level=1.0)
    rho = np.linspace(0, 1, 200001)
    phi = m.of_ratio(rho)
    assert 0.15 < rho[np.argmax(phi)] < 0.22
    assert phi.max() == pytest.approx(1.0, abs=1e-9)  # Pacejka's D is the peak
    # v = 0: finite, uses the documented floor v_min instead of dividing by zero.
    f0 = m.force(0.02, v=0.0)
    assert np.isfinite(f0) and f0 == pytest.approx(m.of_ratio(0.02 / m.v_min), rel=1e-15)
    np.testing.assert_allclose(m.force(-V, v=2.0), -m.force(V, v=2.0), atol=1e-15)
    with pytest.raises(ValueError, match="needs v"):
        m.force(0.1)


def test_friedland_is_odd_and_matches_printed_eq8_for_positive_slip():
    m = FriedlandHysteresis(level=2.0, decay=0.7, K=20.0, eps=0.0)
    rng = np.random.default_rng(0)
    v, z = rng.normal(size=50), rng.normal(size=(50, 1))
    np.testing.assert_allclose(m.force(-v, -z), -m.force(v, z), atol=1e-15)
    pos = v > 0
    F = 1.0  # level = 2F
    printed = F * (1 + np.sign(z[:, 0])) * np.exp(-0.7 * np.abs(v)) * np.sign(v)
    np.testing.assert_allclose(m.force(v, z)[pos], printed[pos], atol=1e-15)


def test_friedland_state_equation_9_and_exact_step():
    m = FriedlandHysteresis(K=20.0)
    z0 = np.array([[0.3]])
    np.testing.assert_allclose(m.dz(0.5, z0), [[-20 * 0.3 + 0.5]])
    # ż = −K z + v with v fixed: z(t) = v/K + (z0 − v/K) e^{−K t}, closed form.
    dt = 0.013
    expected = 0.5 / 20 + (0.3 - 0.5 / 20) * np.exp(-20 * dt)
    np.testing.assert_allclose(m.advance(0.5, z0, dt), [[expected]], rtol=1e-14)


@pytest.mark.parametrize("cls, sigma2", [(LuGre, 0.0), (LuGreServo, 0.4)])
def test_lugre_steady_state_is_the_stribeck_curve(cls, sigma2):
    m = cls(level=1.0)
    assert m.sigma2 == sigma2
    v = np.array([-0.5, -2e-3, -1e-3, 5e-4, 1e-3, 0.01, 1.0])
    z = m.z0((len(v),))
    for _ in range(2000):  # exact steps over 2 s: >= 70 time constants at |v| = 5e-4
        z = m.advance(v, z, 1e-3)
    g = 1 + 0.5 * np.exp(-((v / 1e-3) ** 2))
    stribeck = g * np.sign(v) + sigma2 * v  # Canudas de Wit et al. 1995, steady state
    np.testing.assert_allclose(m.force(v, z), stribeck, rtol=1e-9)
    np.testing.assert_allclose(m.sliding(v), stribeck, rtol=1e-15)


def test_lugre_servo_traction_exceeds_the_friction_level():
    # The 1995 servo set in the Figure 7 setting (level g·μmax = 1): at v_s = 1.85 m/s the
    # steady traction is g + σ2 v = 1 + 0.4·1.85 = 1.74 × the level, unbounded in v_s.
    servo, wheel = LuGreServo(level=1.0), LuGre(level=1.0)
    assert servo.sliding(1.85) == pytest.approx(1.0 + 0.4 * 1.85, rel=1e-12)
    assert servo.peak == math.inf
    assert wheel.sliding(1.85) == pytest.approx(1.0, rel=1e-12)
    assert wheel.peak == 1.5  # stiction·level: the bound proved in LuGre.peak


def _peak_run(model, amp, omega, dt=2e-6, periods=3.0):
    """max |a| of ``model`` under the slip v_s = amp·sin(ω t) with hold loads sweeping ±3
    levels (for the hold models), z advanced by the model's own exact step."""
    n = int(periods * 2 * np.pi / omega / dt)
    t = np.arange(n) * dt
    v_s = amp * np.sin(omega * t)
    hold = 3.0 * model.level * np.sin(0.7 * omega * t + 0.3)
    z = model.z0(()) if model.n_states else None
    worst = 0.0
    for k in range(n):  # scalar loop on the model's kernels: every step is checked
        a = model.force(v_s[k], z, v=max(abs(v_s[k]), 1.0), hold=hold[k])
        worst = max(worst, abs(float(a)))
        if model.n_states:
            z = model.advance(v_s[k], z, dt)
    return worst


@pytest.mark.parametrize("name", [*sorted(FRICTION_MODELS), "reset-integrator:v_damping"])
def test_peak_bounds_the_traction_of_a_fast_reversing_slip(name):
    # A fast sinusoidal slip (2 m/s at 200 rad/s: 400 m/s² through zero slip) sweeps the
    # bristle/spring states through their whole range at each reversal: the worst case for
    # the damping terms. peak is a proved bound for every model (in each model's docstring);
    # 1e-12 relative allows the kernels' rounding.
    if name == "reset-integrator:v_damping":  # the fading form, whose peak is finite
        model = ResetIntegrator(level=1.3, v_damping=1e-3)
        assert model.peak == pytest.approx(
            1.3 * (1.5 + math.sqrt(1e5) * 1e-3 / math.sqrt(2 * math.e))
        )
    else:
        model = FRICTION_MODELS[name](level=1.3)
    worst = _peak_run(model, 2.0, 200.0, periods=2.0)
    assert worst <= model.peak * (1 + 1e-12)
    # ... and the bound is not vacuous: where the model's peak is its sliding (or stiction)
    # level, a slow sinusoid reaches within 2 % of it; LuGre reaches its stiction level
    # sliding steadily at v_s = 1e-4 m/s (g = 1 + 0.5 e^{-0.01}: 0.998 of the peak).
    if name == "lugre":
        z = model.z0(())
        for _ in range(3000):  # exact steps at constant slip: 3 s, 20 time constants
            z = model.advance(1e-4, z, 1e-3)
        assert float(model.force(1e-4, z)) >= 0.99 * model.peak
    elif not name.startswith("reset-integrator") and name not in ("lugre-servo", "lugre-tyre"):
        # (lugre-tyre: its bound is the Stribeck curve's μs at zero slip, where the patch
        # has not deflected yet (Φ = 0): approached by no slip; tests/test_lugre_tyre.py)
        slow = _peak_run(model, 2.0, 2.0, dt=2e-5, periods=1.0)
        assert slow >= 0.98 * model.peak


def test_constant_bristle_damping_breaks_the_bound():
    # Why the wheel's LuGre fades its damping: with constant σ1 (the 1995 form) and σ2 = 0,
    # a fast reversal drives σ1·ż past the stiction level (σ1 ż ≈ 2σ1 v_s while z is still
    # at −s/σ0): the unfaded model's traction exceeds stiction·level by a wide margin.
    constant = LuGre(level=1.0, v_damping=math.inf)
    assert constant.peak == math.inf
    assert _peak_run(constant, 2.0, 200.0, periods=1.0) > 2.0 * 1.5


def test_lugre_presliding_is_a_linear_spring():
    # A slow, tiny displacement (amplitude 1e-7 m, 1 % of Fc/σ0) loads the bristles
    # elastically: F ≈ σ0·z + σ1·ż with z ≈ the displacement, no sliding.
    m = LuGre(level=1.0)
    amp, w = 1e-7, 2 * np.pi

    def rhs(t, y):
        v = amp * w * np.cos(w * t)
        return [v, m.dz(v, np.array([y[1]]))[0]]

    t = np.linspace(0, 1, 501)
    sol = solve_ivp(rhs, (0, 1), [0.0, 0.0], t_eval=t, rtol=1e-10, atol=1e-16, method="Radau")
    disp, z = sol.y
    # The bristle nonlinearity σ0|v|z/g is of order σ0·amp = 1e-2 relative: z tracks disp to 1 %.
    np.testing.assert_allclose(z, disp, atol=0.02 * amp)
    f = m.force(amp * w * np.cos(w * t), z[:, None])
    assert np.max(np.abs(f)) < 0.02 * m.level  # far below breakaway


def test_lugre_exact_step_matches_solve_ivp():
    m = LuGre(level=1.0)
    v, z0, dt = 0.003, np.array([2e-6]), 2e-4
    sol = solve_ivp(lambda t, z: m.dz(v, z), (0, dt), z0, rtol=1e-12, atol=1e-18, method="Radau")
    np.testing.assert_allclose(m.advance(v, z0[None], dt)[0], sol.y[:, -1], rtol=1e-8)


def test_reset_integrator_holds_at_limit_and_peaks_at_stiction():
    m = ResetIntegrator(level=1.0, z_max=1e-5, stiction=1.5, damping=0.0)
    zmax = np.array([[1e-5]])
    np.testing.assert_array_equal(m.dz(0.2, zmax), [[0.0]])  # held: moving outward
    np.testing.assert_array_equal(m.dz(-0.2, zmax), [[-0.2]])  # released moving back
    assert m.force(0.2, zmax)[()] == pytest.approx(1.0)  # Coulomb level once held
    assert m.force(0.0, np.array([[0.999999e-5]]))[()] == pytest.approx(1.5, rel=1e-5)
    np.testing.assert_array_equal(m.advance(1.0, np.array([[0.0]]), 1.0), [[1e-5]])


@pytest.mark.parametrize("name", sorted(FRICTION_MODELS))
def test_models_broadcast_like_a_loop(name):
    m = FRICTION_MODELS[name]()
    v_s = np.array([-0.4, -1e-5, 0.0, 2e-4, 0.03, 1.2])
    kw = {"v": np.full(6, 0.7), "hold": np.linspace(-2, 2, 6)}
    z = None
    if m.n_states:
        z = np.linspace(-1e-5, 1e-5, 6)[:, None]
    vec = m.force(v_s, z, **kw)
    loop = [
        m.force(v_s[i], None if z is None else z[i], v=kw["v"][i], hold=kw["hold"][i])
        for i in range(6)
    ]
    np.testing.assert_array_equal(vec, np.array(loop).reshape(6))
    assert vec.shape == (6,)


@pytest.mark.parametrize(
    "cls,kwargs,match",
    [
        (SoftCoulomb, {"sharpness": 0.0}, "sharpness"),
        (Coulomb, {"stiction": 0.5}, "stiction"),
        (Coulomb, {"level": -1.0}, "level"),
        (LuGre, {"sigma0": -1.0}, "sigma0"),
        (Hysteresis, {"breakaway": 1.5}, "breakaway"),
        (Adhesion, {"C": 2.5}, "C"),
        (FriedlandHysteresis, {"K": float("nan")}, "K"),
    ],
)
def test_bad_parameters_are_refused_by_name(cls, kwargs, match):
    with pytest.raises(ValueError, match=match):
        cls(**kwargs)


def test_static_models_have_no_state():
    with pytest.raises(TypeError, match="static"):
        SoftCoulomb().dz(0.0, np.zeros(1))


def _lugre_under_sinusoidal_slip(method, atol, max_step):
    # One period of v_s = 2 sin(0.05 t) (a slow slip reversal at t = 20π s), z alone.
    m = LuGre(level=1.0)
    w = 0.05
    t = np.linspace(0, 2 * np.pi / w, 2001)
    sol = solve_ivp(
        lambda tt, z: m.dz(2.0 * np.sin(w * tt), z),
        (0, t[-1]),
        [0.0],
        method=method,
        t_eval=t,
        rtol=1e-10,
        atol=atol,
        max_step=max_step,
    )
    assert sol.success  # every failure below is silent
    v = 2.0 * np.sin(w * t)
    # Reference: the quasi-steady deflection z* = sgn(v) g(v)/σ0 (ż = 0 at fixed v). z relaxes
    # to it at σ0|v|/g >= 700/s wherever |v| > 0.01 m/s, while z* moves at most 1e-9 m/s
    # there: the lag is below 1e-12 m, 1e-7 of z*.
    zs = np.sign(v) * (1 + 0.5 * np.exp(-((v / 1e-3) ** 2))) / 1e5
    mask = (np.abs(v) > 0.01) & (t > 1.0)
    return sol.y[0][mask], zs[mask]


@pytest.mark.slow
@pytest.mark.parametrize(
    "method,max_step",
    [(m, s) for m in ("LSODA", "BDF", "Radau") for s in (np.inf, 10.0)]
    + [("LSODA", 0.01), ("BDF", 0.01)],
)
def test_lugre_state_follows_a_slow_slip_reversal_at_tight_atol(method, max_step):
    # At atol 1e-10 (1e-5 of the bristle scale 1/σ0, the engine's default) every method
    # follows the switch, bounded step or not. max_step 0.01 s is the engine's default.
    z, zs = _lugre_under_sinusoidal_slip(method, 1e-10, max_step)
    np.testing.assert_allclose(z, zs, rtol=0, atol=3e-6 * 1e-5)  # measured <= 2e-6 of 1/σ0


@pytest.mark.parametrize("method", ["LSODA", "BDF"])
def test_lugre_state_misses_the_reversal_with_loose_atol_and_unbounded_steps(method):
    # The silent stall of the issue: atol 1e-8 is 1e-3 of the deflection scale, and with no
    # step bound the multistep methods step across the reversal and keep the old branch for
    # half the period, reporting success. A step bound (10 s here) removes it. If this test
    # starts failing, SciPy's solvers got more careful; the recommendation stands.
    z, zs = _lugre_under_sinusoidal_slip(method, 1e-8 if method == "LSODA" else 1e-6, np.inf)
    assert np.mean(np.sign(z) != np.sign(zs)) > 0.45
    z, zs = _lugre_under_sinusoidal_slip(method, 1e-8, 10.0)
    assert np.all(np.sign(z) == np.sign(zs))


def test_errata_e7_friedland_traction_depends_on_slip_not_cart_velocity():
    # Eqs. (8)-(9) print v; the traction must depend on v_s (a cart at rest under a spinning
    # wheel is pushed). In steady slip z = v_s/K, so a = level e^{−d v_s} whatever v.
    m = FriedlandHysteresis(level=2.0, decay=0.3, K=50.0, eps=0.0)
    v_s = np.array([0.2, 1.0, 2.5])
    a = m.force(v_s, (v_s / 50.0)[:, None], v=np.zeros(3))
    np.testing.assert_allclose(a, 2.0 * np.exp(-0.3 * v_s), rtol=1e-15)


def _friedland_loop(v_s_of_t, dv_s_of_t, K):
    # a·dv_s/dt of the printed eq. (8) (eps = 0; equal to ours for v_s > 0, erratum E5),
    # given z(t) of eq. (9).
    m = FriedlandHysteresis(level=2.0, decay=0.1, K=K, eps=0.0)
    return m, lambda t, z: float(m.force(v_s_of_t(t), np.array([z(t)]))) * dv_s_of_t(t)


def test_errata_e9_no_loop_without_slip_reversal():
    # v_s = 1 + 0.5 sin t never reverses; after the transient z = 1/K + 0.5 (K sin t −
    # cos t)/(K² + 1) > 0, so a = 2F e^{−d v_s}, single-valued: the loop area ∮ a dv_s over a
    # period is zero (adaptive quadrature of a smooth integrand: below 1e-12 of F ΔV = 1).
    from scipy.integrate import quad

    K = 100.0
    _, integrand = _friedland_loop(lambda t: 1 + 0.5 * np.sin(t), lambda t: 0.5 * np.cos(t), K)
    z = lambda t: 1 / K + 0.5 * (K * np.sin(t) - np.cos(t)) / (K * K + 1)  # noqa: E731
    area = quad(lambda t: integrand(t, z), 0.0, 2 * np.pi, epsabs=1e-13, limit=200)[0]
    assert abs(area) < 1e-12


def test_errata_e9_reversing_slip_loop_only_within_a_omega_over_k():
    # v_s = A sin ωt, steady z = A (K sin ωt − ω cos ωt)/(K² + ω²): z crosses zero φ/ω after
    # v_s, φ = atan(ω/K). Only in that lag is sgn z ≠ sgn v_s, and there the (odd, E5)
    # traction F (sgn v_s + sgn z) e^{−d|v_s|} is zero; elsewhere it is the single-valued
    # 2F e^{−d|v_s|} sgn v_s. So the "loop" lives in |v_s| < A sin φ (5.0e-3 m/s here) and
    # its peak, at v_s → 0, is at zero slip: the opposite of Figure 3's lower branch.
    A, w, K = 0.5, 1.0, 100.0
    m = FriedlandHysteresis(level=2.0, decay=0.1, K=K, eps=0.0)
    t = np.linspace(0, 2 * np.pi, 2_000_001)
    v = A * np.sin(w * t)
    z = A * (K * np.sin(w * t) - w * np.cos(w * t)) / (K * K + w * w)
    a = m.force(v, z[:, None])
    single = 2.0 * np.exp(-0.1 * np.abs(v)) * np.sign(v)
    off = (np.abs(a - single) > 1e-12) & (v != 0)
    edge = A * np.sin(np.arctan(w / K))
    # The grid resolves v_s to A ω Δt = 1.6e-6 m/s, 3e-4 of the edge.
    assert np.max(np.abs(v[off])) == pytest.approx(edge, rel=4e-4)
    assert np.all(a[off] == 0.0)
    s = np.linspace(1e-6, 3.0, 10001)
    assert np.argmax(m.sliding(s)) == 0  # e^{−d|v|}: largest at zero slip


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["analytic", "mujoco"])
def test_closed_loop_traction_stays_below_peak(engine):
    # The Figure 7 setting (law 22, step 50, torque limit 10 m/s²: the slip runs up to
    # ~2 m/s): on both engines every model's logged traction stays within its peak. The
    # 1995 servo set shows why it is not the wheel's default: at breakaway its constant
    # bristle damping gives σ1·ż ≈ 316 s/m × 1 cm/s, 2.1 (analytic) and 3.2 (MuJoCo) levels.
    from mjtraction import Case
    from mjtraction.engines import simulate

    def run(spec):
        case = Case.from_specs(
            friction=spec, controller="slip", u_max=10.0, x_r=50.0, duration=10.0, output_dt=1e-3
        )
        return case, simulate(case, engine)

    for name in sorted(FRICTION_MODELS):
        case, traj = run(name)
        assert np.max(np.abs(traj.f)) <= case.friction.peak * (1 + 1e-9), name
    _, servo = run("lugre-servo")
    assert np.max(np.abs(servo.f)) > 1.6
