"""Describing functions, the stability criteria (19)-(23) and the critical-step search."""

import math

import control
import numpy as np
import pytest
from reference_coulomb import XC_COULOMB, XC_SOFT, orbit_closed_form

from mjtraction import Case, simulate
from mjtraction.analysis.describing import (
    certified_convergence,
    characteristic_polynomial,
    critical_amplitude,
    critical_gain,
    critical_step,
    describing_function,
    is_stable,
    limit_cycle_frequency,
    outcome,
    outcome_arrays,
    printed_slip_criterion,
    slip_growing,
)
from mjtraction.closedloop import ClosedLoop
from mjtraction.control.laws import PDController, SlipController
from mjtraction.engines.analytic import integrate
from mjtraction.friction import (
    Adhesion,
    Coulomb,
    FriedlandHysteresis,
    Hysteresis,
    LuGre,
    ResetIntegrator,
    SoftCoulomb,
)
from mjtraction.params import PlantParams

A = np.array([0.05, 0.3, 1.0, 3.0])


def test_coulomb_describing_function_closed_form():
    np.testing.assert_allclose(
        describing_function(Coulomb(level=1.7), A).real, 4 * 1.7 / (np.pi * A), rtol=1e-10
    )


def test_relay_models_match_python_controls_relay_object():
    # python-control's own relay (hysteresis width c = 0) has the closed form 4b/(πA):
    # an implementation independent of ours. Our adaptive quadrature is good to 1e-11.
    for model in (Coulomb(level=1.7), ResetIntegrator(level=0.6)):
        relay = control.relay_hysteresis_nonlinearity(model.level, 0.0)
        theirs = np.array([relay.describing_function(a) for a in A])
        np.testing.assert_allclose(describing_function(model, A), theirs, rtol=1e-10)


def test_soft_coulomb_describing_function_matches_python_control_on_tanh():
    # python-control's fixed-grid integration of K tanh(s x), written here (not the model's
    # sliding curve). The integrand is smooth and periodic, so the rectangle rule converges
    # geometrically: at 20000 points it is exact to rounding even for s·A = 5.
    for sharp in (5.0, 100.0):
        model = SoftCoulomb(level=0.8, sharpness=sharp)
        theirs = control.describing_function(
            lambda x, s=sharp: 0.8 * np.tanh(s * x), A, num_points=20000
        )
        np.testing.assert_allclose(describing_function(model, A), np.real(theirs), rtol=1e-9)


def test_lugre_describing_function_closed_form():
    # Steady state a = level (g(v) sgn v + σ2 v), g = 1 + (β − 1) e^{−(v/v_S)²}. With
    # t = cos θ, ∫_0^{π/2} e^{−a² sin²θ} sin θ dθ = e^{−a²} ∫_0^1 e^{a² t²} dt = D(a)/a
    # (D: Dawson's integral), so N = level (4/(πA)) (1 + (β − 1) D(a)/a) + level σ2,
    # a = A/v_S.
    from scipy.special import dawsn

    m = LuGre(level=1.3)
    amps = np.array([2e-4, 1e-3, 3e-3, 0.05, 1.0, 3.0])
    a = amps / m.v_stribeck
    ref = 1.3 * (4 / (np.pi * amps) * (1 + 0.5 * dawsn(a) / a) + m.sigma2)
    got = describing_function(m, amps).real
    np.testing.assert_allclose(got[:4], ref[:4], rtol=1e-9)
    # For A >= 1000 v_S the Stribeck bump is 1e-3 rad wide at θ = 0 and the adaptive
    # quadrature under-resolves it: 1.9e-7 relative measured at A = 1 m/s (the closed form
    # agrees with a 2000-panel quadrature to 1e-15). Bound kept at 1e-6 until
    # describing_function gets a breakpoint at θ ≈ asin(v_S/A).
    np.testing.assert_allclose(got[4:], ref[4:], rtol=1e-6)


def test_friedland_describing_function_closed_form():
    # eps = 0: steady state a = level sgn(v) e^{−d|v|}. With x = d A,
    # ∫_0^{π/2} sin θ e^{−x sin θ} dθ = 1 − (π/2)(I1(x) − L1(x)) (I: modified Bessel,
    # L: modified Struve; differentiate ∫ e^{−x sin θ} dθ = (π/2)(I0 − L0)), so
    # N = (4 level/(πA)) (1 − (π/2)(I1(x) − L1(x))).
    from scipy.special import iv, modstruve

    m = FriedlandHysteresis(level=2.0, decay=0.7, eps=0.0)
    x = 0.7 * A
    ref = 4 * 2.0 / (np.pi * A) * (1 - np.pi / 2 * (iv(1, x) - modstruve(1, x)))
    np.testing.assert_allclose(describing_function(m, A).real, ref, rtol=1e-9)


def test_hysteresis_describing_function_closed_form():
    # Branches hi = level(b + (1 − b)ψ), lo = level ψ, ψ(s) = (s/v_p) e^{1 − s/v_p}. Upper
    # branch on (0, π/2), lower on (π/2, π):
    #   Re N = (2/(πA)) ∫_0^{π/2} (hi + lo)(A sin θ) sin θ dθ
    #        = (2 level/(πA)) (b + (2 − b) e J(x)),  x = A/v_p,
    #   J(x) = ∫_0^{π/2} x sin²θ e^{−x sin θ} dθ = (π/2)(x (I0 − L0) − (I1 − L1)),
    #   Im N = (2/(πA)) ∫_0^1 (hi − lo)(A t) dt = (2 level b/(πA)) (1 − (e/x)(1 − (1+x)e^{−x})).
    from scipy.special import iv, modstruve

    # v_peak = 1 keeps x <= 3: beyond ~10, I0 − L0 cancels to 1e-5 in double precision.
    m = Hysteresis(level=1.4, breakaway=0.3, v_peak=1.0)
    x = A / 1.0
    J = np.pi / 2 * (x * (iv(0, x) - modstruve(0, x)) - (iv(1, x) - modstruve(1, x)))
    re = 2 * 1.4 / (np.pi * A) * (0.3 + 1.7 * np.e * J)
    im = 2 * 1.4 * 0.3 / (np.pi * A) * (1 - np.e / x * (1 - (1 + x) * np.exp(-x)))
    got = describing_function(m, A)
    np.testing.assert_allclose(got.real, re, rtol=1e-9)
    np.testing.assert_allclose(got.imag, im, rtol=1e-9)


def test_errata_e8_static_describing_functions_are_real_positive_and_minus_1_over_n_negative():
    # "The describing function lies on the negative real axis" (section 3.2): for an odd
    # single-valued f, N = (4/πA) ∫_0^{π/2} f(A sin θ) sin θ dθ is real, and positive where f
    # has the sign of its argument. What lies on the negative real axis is the critical
    # locus −1/N of 1 + N L(jω) = 0.
    for model in (Coulomb(), SoftCoulomb(), LuGre(), FriedlandHysteresis(), ResetIntegrator()):
        n = describing_function(model, A)
        assert np.all(n.imag == 0) and np.all(n.real > 0), model.name
        np.testing.assert_array_equal(np.angle(-1 / n), np.pi)


def test_hysteresis_describing_function_matches_python_control_with_memory():
    model = Hysteresis()

    class Branch:
        """Feeds python-control's sinusoid through the branch rule: upper while |v| grows."""

        def __init__(self):
            self.prev = 0.0

        def __call__(self, x):
            x = float(x)
            lo, hi = model.branches(x)
            val = math.copysign(hi if abs(x) >= abs(self.prev) else lo, x)
            self.prev = x
            return float(val)

    ours = describing_function(model, A[1:])
    theirs = [
        control.describing_function(Branch(), a, num_points=20000, zero_check=False) for a in A[1:]
    ]
    # Three branch switches per period on a fixed grid: O(1/num_points) again.
    np.testing.assert_allclose(ours, np.array(theirs).ravel(), rtol=1e-3)
    assert np.all(ours.imag > 0)  # the loop makes the describing function complex


def test_describing_function_refuses_what_it_cannot_do():
    with pytest.raises(TypeError, match="cart velocity"):
        describing_function(Adhesion(), 1.0)
    with pytest.raises(ValueError, match="amplitude"):
        describing_function(Coulomb(), -1.0)


def _numeric_poly(plant, ctrl, n_gain):
    # Linearize the actual closed-loop RHS with a central-difference Jacobian at the
    # equilibrium (x = x_r, v = v_s = 0). Soft Coulomb linearizes to a = K·sharpness·v_s.
    sharp = 10.0
    fr = SoftCoulomb(level=n_gain / sharp, sharpness=sharp)
    loop = ClosedLoop(fr, ctrl, None, c=plant.c, x_r=2.0)
    y = np.array([2.0, 0.0, 0.0])
    h = 1e-7

    def rhs(y):
        return loop.rhs(0.0, y[None, :])[0]

    jac = np.column_stack([(rhs(y + h * e) - rhs(y - h * e)) / (2 * h) for e in np.eye(3)])
    return np.poly(jac), jac


@pytest.mark.parametrize("n_gain", [0.3, 1.0, 4.0])
def test_eq19_matches_numeric_linearization(n_gain):
    plant, ctrl = PlantParams(c=1.7), PDController(G1=1.0, G2=1.414)
    num, _ = _numeric_poly(plant, ctrl, n_gain)
    # Central differences on a polynomial-free RHS (tanh near 0): error ~h² ~ 1e-14,
    # rounding ~1e-16/h ~ 1e-9.
    np.testing.assert_allclose(num, characteristic_polynomial(n_gain, plant, ctrl), atol=1e-6)
    # eq. (19) as printed: s³ + c g N s² + g N G2 s + g N G1 (our N is the paper's g·N).
    np.testing.assert_allclose(num, [1, plant.c * n_gain, n_gain * 1.414, n_gain], atol=1e-6)


@pytest.mark.parametrize("n_gain", [0.3, 1.0])
def test_slip_law_polynomial_is_the_derived_one_not_the_printed_one(n_gain):
    plant, ctrl = PlantParams(c=1.7), SlipController(G1=1.0, G2=4.0, G3=25.0)
    num, _ = _numeric_poly(plant, ctrl, n_gain)
    derived = [1, plant.c * n_gain + 25.0, n_gain * 4.0, n_gain * 1.0]
    printed = [1, plant.c * n_gain, n_gain * 4.0 + 25.0, n_gain * 1.0]  # before eq. (23)
    np.testing.assert_allclose(num, derived, atol=1e-6)
    np.testing.assert_allclose(num, characteristic_polynomial(n_gain, plant, ctrl), atol=1e-6)
    assert np.max(np.abs(num - printed)) > 1.0  # erratum E3


def test_eq20_boundary_and_eq21_frequency_from_eigenvalues():
    plant, ctrl = PlantParams(c=1.7), PDController(G1=1.3, G2=1.414)
    n_star = critical_gain(plant, ctrl)
    assert n_star == pytest.approx(1.3 / (1.7 * 1.414), rel=1e-15)  # eq. (20)
    for factor, stable in ((1.01, True), (0.99, False)):
        _, jac = _numeric_poly(plant, ctrl, factor * n_star)
        assert (np.max(np.linalg.eigvals(jac).real) < 0) == stable
        assert bool(is_stable(factor * n_star, plant, ctrl)) == stable
    _, jac = _numeric_poly(plant, ctrl, n_star)
    ev = np.linalg.eigvals(jac)
    pair = ev[np.argsort(np.abs(ev.real))[:2]]
    # On the boundary the pair sits on the imaginary axis at Ω = √(G1/c) (eq. 21).
    assert np.max(np.abs(pair.real)) < 1e-6
    assert np.max(np.abs(pair.imag)) == pytest.approx(math.sqrt(1.3 / 1.7), rel=1e-6)
    assert limit_cycle_frequency(plant, ctrl) == pytest.approx(math.sqrt(1.3 / 1.7), rel=1e-14)


def test_slip_law_has_no_boundary_at_the_papers_gains():
    plant, ctrl = PlantParams(), SlipController(G1=1.0, G2=4.0, G3=25.0)
    assert math.isnan(critical_gain(plant, ctrl))
    n = np.logspace(-6, 2, 50)
    assert is_stable(n, plant, ctrl).all()
    assert printed_slip_criterion(n, plant, ctrl).all()
    # Where derived and printed (23) part: G2 G3 < G1 < c G3 with small N.
    weak = SlipController(G1=1.0, G2=0.1, G3=2.0)
    assert not is_stable(1e-3, plant, weak) and printed_slip_criterion(1e-3, plant, weak)


def test_critical_amplitude_coulomb_closed_form():
    # 4K/(πA*) = G1/(c G2)  ⇒  A* = 4 K c G2 / (π G1).
    plant, ctrl = PlantParams(c=1.3), PDController(G1=1.0, G2=1.414)
    assert critical_amplitude(Coulomb(level=0.9), plant, ctrl) == pytest.approx(
        4 * 0.9 * 1.3 * 1.414 / (math.pi * 1.0), rel=1e-8
    )


def test_outcome_arrays_classifies_synthetic_traces():
    t = np.linspace(0, 10, 1001)
    x = np.stack(
        [
            1 - np.exp(-2 * t),  # settled
            1 + t * np.sin(3 * t),  # growing oscillation
            1 - np.exp(-0.3 * t),  # still settling: final error 5-8 %
            np.full_like(t, np.nan),
        ]
    )
    # A NaN trace is a numerical failure (issue 26), diverged only where it ran away.
    np.testing.assert_array_equal(
        outcome_arrays(t, x, 1.0), ["converged", "diverged", "undecided", "failed"]
    )
    np.testing.assert_array_equal(
        outcome_arrays(t, x, 1.0, ran_away=[0, 0, 0, 1]),
        ["converged", "diverged", "undecided", "diverged"],
    )


def test_outcome_arrays_decisive_mode_and_slip_growth():
    t = np.linspace(0, 10, 1001)
    x = np.stack([np.ones_like(t), 1 + np.sin(t), 1 + np.sin(t), np.full_like(t, np.inf)])
    got = outcome_arrays(t, x, 1.0, certified=[True, False, False, False], growing=[0, 1, 0, 0])
    np.testing.assert_array_equal(got, ["converged", "diverged", "undecided", "failed"])
    # Slip episodes of alternating sign, peak ratio r per episode (dead band 0.01 m/s).
    tt = np.linspace(0, 12 * np.pi, 60001)
    half = np.floor(tt / np.pi)
    traces = np.stack([np.sin(tt) * r**half for r in (1.05, 1.0, 0.9, 1.01)])
    np.testing.assert_array_equal(slip_growing(traces, 0.01), [True, False, False, False])
    assert slip_growing(traces[3], 0.01, growth=0.005)  # 1 % per peak passes a 0.5 % bar
    # The episode still running counts with its peak so far: growing once it passes 1.02×.
    assert not slip_growing(traces[0, : 60001 * 11 // 12 - 5000], 0.01, count=13)


@pytest.mark.parametrize("G2", [1.414, 2.0, 5.0], ids=["under", "critical", "over"])
def test_rolling_sup_is_the_sup_of_the_closed_form(G2):
    # c ü + G2 u̇ + G1 u = 0 sampled densely with the matrix exponential: the sampled max is
    # below the true sup by at most h²/8·max|ü| ~ 1e-9 at h = 4e-4 s.
    from scipy.linalg import expm

    from mjtraction.analysis.convergence import _rolling_sup

    c, G1 = 1.3, 0.9
    M = np.array([[0.0, 1.0], [-G1 / c, -G2 / c]])
    rng = np.random.default_rng(1)
    y0 = rng.normal(size=(2, 12))
    ts = np.arange(0, 60, 4e-4)
    step = expm(M * 4e-4)
    traj = [y0]
    for _ in range(len(ts) - 1):
        traj.append(step @ traj[-1])
    sampled = np.max(np.abs(np.array(traj)[:, 0, :]), axis=0)
    sup = _rolling_sup(y0[0], y0[1], c, G1, G2)
    np.testing.assert_allclose(sup, sampled, rtol=0, atol=1e-8)
    assert np.all(sup >= sampled - 1e-12)


def test_drive_gain_is_the_l1_norm_of_the_impulse_response():
    # The response of ū = −G1 e − G2 w to v_s through (e, w)' = A (e, w) + b v_s,
    # b = (−1/c, (G2/c − G3)/c), plus the direct term |G2/c − G3|; trapezoid on 4e-4 s.
    from scipy.linalg import expm

    from mjtraction.analysis.convergence import _drive_gain

    for c, G1, G2, G3 in ((1.0, 1.0, 1.414, 0.0), (1.7, 1.3, 4.0, 25.0)):
        M = np.array([[0.0, 1.0], [-G1 / c, -G2 / c]])
        k = G2 / c - G3
        b = np.array([-1.0 / c, k / c])
        h, step, y = [], expm(M * 4e-4), b
        for _ in range(200_000):  # 80 s: 40+ time constants
            h.append(abs(-G1 * y[0] - G2 * y[1]))
            y = step @ y
        l1 = np.trapezoid(h, dx=4e-4) + abs(k)
        assert _drive_gain(c, G1, G2, G3) == pytest.approx(l1, rel=1e-6)


def test_stick_certificate_is_the_exact_rolling_phase():
    # At zero slip on Coulomb friction the certificate must say "never breaks away" exactly
    # when the event-driven reference, which scans the closed-form rolling phase, does.
    from reference_coulomb import CoulombLoop

    case = Case(x_r=2.0)
    ref = CoulombLoop(x_r=2.0)
    rng = np.random.default_rng(2)
    u, v = rng.uniform(-1, 1, 200), rng.uniform(-3, 3, 200)  # sticking now: |u/c| < K
    x = 2.0 - u - 1.414 * v
    cert = certified_convergence(case, x, v, np.zeros_like(x))
    exact = [math.isinf(ref._roll_breakaway(xi - 2.0, vi)) for xi, vi in zip(x, v, strict=True)]
    np.testing.assert_array_equal(cert, np.array(exact))
    assert 0.2 < cert.mean() < 0.9  # both kinds of state were drawn


@pytest.mark.slow
def test_certified_states_converge_when_integrated():
    # Soundness of both certificates on the model the analytic engine integrates: from
    # certified states with slip, the contact keeps sticking (Coulomb: |v_s| never grows)
    # or the slip stays in the band (soft Coulomb), and the error goes to zero.
    rng = np.random.default_rng(3)
    for fr, vs_scale in ((Coulomb(), 2e-5), (SoftCoulomb(), 0.02)):
        case = Case(friction=fr, x_r=1.0)
        n = 400
        y = np.stack([rng.uniform(0, 2, n), rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)])
        y[2] *= vs_scale
        ok = certified_convergence(case, *y)
        assert ok.sum() >= 10, fr.name
        loop = ClosedLoop.of_cases([case])
        t = np.linspace(0, 40, 4001)
        for y0 in y[:, ok].T[:10]:
            sol = integrate(loop, t, y0, max_step=0.01)
            if fr.name == "coulomb":
                assert np.all(np.abs(sol[2]) <= abs(y0[2]) * (1 + 1e-6) + 1e-15)
            else:
                assert np.all(np.abs(sol[2]) < 0.03)
            assert abs(sol[0, -1] - 1.0) < 1e-6


def test_exact_coulomb_critical_step_and_orbit():
    from reference_coulomb import CoulombLoop
    from reference_coulomb import critical_step as exact_critical_step

    xc = exact_critical_step(xtol=1e-10)
    assert xc == pytest.approx(XC_COULOMB, rel=1e-9)
    T, v0, amp = orbit_closed_form()
    assert (2 * T, math.pi / T, amp) == pytest.approx(
        (4 * math.sqrt(3), 0.906900, 2.203146), abs=1e-6
    )
    # Started on the orbit, the event-driven reference repeats it: 8 half periods, each
    # exact to rounding amplified by the orbit's multiplier (about 3 per half period).
    loop = CoulombLoop(x_r=xc)
    phases, _ = loop.run(8 * T, x0=xc, v0=v0)
    slides = [p for p in phases if p.sigma != 0][:8]
    np.testing.assert_allclose([p.t1 - p.t0 for p in slides], T, rtol=1e-9)
    np.testing.assert_allclose(loop.slip_peaks(slides), amp, rtol=1e-9)
    # The run from rest just inside the boundary shadows it (deviation 1e-9 relative grows
    # by about 3 per half period: 1e-3 of the amplitude after 12 half periods).
    phases, out = CoulombLoop(x_r=xc * (1 - 1e-9)).run(400.0)
    assert out == "converged"
    slides = [p for p in phases if p.sigma != 0]
    np.testing.assert_allclose([p.t1 - p.t0 for p in slides[6:12]], T, rtol=1e-3)


@pytest.mark.slow
def test_soft_coulomb_reference_value_straddles():
    from reference_coulomb import soft_decide

    # ±3e-5 is 300× the reference's bisection width and covers its rtol sensitivity.
    assert soft_decide(XC_SOFT * (1 - 3e-5)) == "converged"
    assert soft_decide(XC_SOFT * (1 + 3e-5)) == "diverged"


@pytest.mark.parametrize("delta", [-2e-4, 2e-4])
def test_outcome_near_the_boundary_decides_like_the_exact_reference(delta):
    # 2e-4 from the boundary a 30 s run has left the orbit (exact: escape by 24 s); the
    # analytic engine's regularized Coulomb boundary sits 6e-5 above the exact one.
    from reference_coulomb import CoulombLoop, decide

    x_r = XC_COULOMB * (1 + delta)
    assert outcome(simulate(Case(x_r=x_r))) == decide(CoulombLoop(x_r=x_r))


def test_a_run_still_on_the_orbit_is_undecided_and_a_longer_one_decides():
    # The regularized Coulomb's boundary sits 6.3e-5/(stick_rate/1e4) above the exact one;
    # at stick_rate 1e6 (6e-7) the engine resolves x_c (1 ± 1e-6), where the exact runs
    # leave the orbit at 40.6 s (inside) and 37.5 s (outside): undecided at 30 s (the
    # window criterion said diverged for both), decided as the reference at 60 s.
    base = Case(friction=Coulomb(stick_rate=1e6))
    for delta, final in ((-1e-6, "converged"), (1e-6, "diverged")):
        case = base.replace(x_r=XC_COULOMB * (1 + delta))
        assert outcome(simulate(case)) == "undecided"
        assert outcome(simulate(case.replace(duration=60.0))) == final


@pytest.mark.slow
def test_critical_step_is_the_exact_value():
    # Bisection to rtol 1e-4 (result below the engine's boundary by at most that), and the
    # engine's boundary is above the exact one by the stick regularization, 6.3e-5 at
    # stick_rate 1e4 (6.3e-6 at 1e5: it scales like 1/stick_rate).
    got = critical_step(Case(), progress=False)
    assert XC_COULOMB * (1 - 1e-4) <= got <= XC_COULOMB * (1 + 7e-5)
    # Soft Coulomb: LSODA at rtol 1e-8 against the tight reference.
    got = critical_step(Case(friction=SoftCoulomb()), progress=False)
    assert XC_SOFT * (1 - 1.2e-4) <= got <= XC_SOFT * (1 + 2e-5)
    # The paper's 3.1 "slightly too large" is outside: 5.5 % below the boundary.
    assert got > 3.1 * 1.05


def test_outcome_helpers_refuse_bad_input_by_name():
    with pytest.raises(ValueError, match="max_duration"):
        critical_step(Case(), max_duration=10.0, progress=False)
    with pytest.raises(ValueError, match="rtol"):
        critical_step(Case(), rtol=0.0, progress=False)
    with pytest.raises(ValueError, match="count"):
        slip_growing(np.zeros(10), 0.01, count=1)


@pytest.mark.slow
def test_decided_outcomes_agree_with_the_exact_reference_over_a_grid():
    # Wherever a 30 s analytic run says converged or diverged, the exact event-driven loop run
    # for up to 600 s says the same (c, G2, stiction and the step varied; the sticking and
    # growth rules are what is under test). Measured on 120 such cases: no disagreement,
    # 4 undecided; here 40 cases, at most 4 may be undecided.
    from reference_coulomb import CoulombLoop, decide

    undecided = 0
    for c in (1.0, 1.7):
        for G2 in (1.0, 2.5):
            for stiction in (1.0, 1.3):
                for x_r in (1.5, 2.6, 3.7, 4.9, 6.0):
                    ref = decide(CoulombLoop(c=c, G2=G2, Ks=stiction, x_r=x_r), t_end=600.0)
                    case = Case(
                        plant=PlantParams(c=c),
                        controller=PDController(G2=G2),
                        friction=Coulomb(stiction=stiction),
                        x_r=x_r,
                    )
                    got = outcome(simulate(case))
                    undecided += got == "undecided"
                    assert got in (ref, "undecided"), (c, G2, stiction, x_r)
    assert undecided <= 4


@pytest.mark.parametrize("x_r", [3.5, 32.8])
def test_runs_above_the_exact_critical_step_are_judged_diverged(x_r):
    # Above the exact critical step (tests/reference_coulomb.py: 3.2810) law (18) diverges.
    # At 3.5 the slip episodes grow (1.7, 3.7, 7.2, 30, 234 m/s) while the last one has
    # only begun; at 32.8 the wheel spins up without reversing (131 then 1989 m/s). Both
    # must be "diverged" after 40 s, not "undecided".
    from reference_coulomb import XC_COULOMB

    assert x_r > XC_COULOMB
    assert outcome(simulate(Case.from_specs(x_r=x_r, duration=40.0))) == "diverged"
