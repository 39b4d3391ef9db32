"""The reduced analytic model (15)-(17) in closed loop: physics checks and the paper's results."""

import numpy as np
import pytest
from scipy.linalg import expm

from mjtraction import Case, Diverged, simulate
from mjtraction.analysis.describing import outcome
from mjtraction.closedloop import ClosedLoop
from mjtraction.control.laws import PDController, SlipController
from mjtraction.control.observer import SlipObserver
from mjtraction.engines.analytic import integrate
from mjtraction.friction import (
    Coulomb,
    FriedlandHysteresis,
    LuGre,
    LuGreServo,
    ResetIntegrator,
    SoftCoulomb,
)
from mjtraction.params import PlantParams


def test_rolling_without_slipping_follows_eq13():
    # Friction far above what the PD step asks for: the wheel never slips, and the cart
    # obeys (m + J/r²) v̇ = τ/r, i.e. v̇ = u/c (eq. 13). Reference: the linear closed loop
    # ẍ = (G1 (x_r − x) − G2 ẋ)/c solved with the matrix exponential.
    plant = PlantParams(c=2.5, g_mu_max=10.0)
    ctrl = PDController(G1=1.0, G2=1.414)
    case = Case(
        plant=plant,
        friction=Coulomb(level=10.0),
        controller=ctrl,
        x_r=1.0,
        duration=15.0,
        output_dt=0.05,
    )
    traj = simulate(case)
    assert np.max(np.abs(traj.v_s)) == 0.0  # stuck exactly: the slip acceleration is 0
    A = np.array([[0, 1], [-ctrl.G1 / plant.c, -ctrl.G2 / plant.c]])
    ref = np.array([(expm(A * t) @ [-1.0, 0.0])[0] + 1.0 for t in traj.t])
    # LSODA at rtol 1e-8 / atol 1e-10 over 15 s: errors of order 1e-8 of the step.
    np.testing.assert_allclose(traj.x, ref, atol=1e-7)
    np.testing.assert_allclose(traj.f, traj.u / plant.c, atol=1e-12)


def test_slipping_at_full_friction_accelerates_at_g_mu_max():
    # A step of 10 asks for u = 10 > c·g·μmax: the wheel spins up and the cart accelerates
    # at exactly g·μmax (Coulomb) while v_s > 0.
    plant = PlantParams(c=1.0, g_mu_max=0.8)
    case = Case(plant=plant, friction=Coulomb(level=0.8), x_r=10.0, duration=2.0, output_dt=0.01)
    traj = simulate(case)
    slipping = traj.v_s > 1e-3
    assert slipping[1:50].all()
    np.testing.assert_allclose(traj.v[slipping], 0.8 * traj.t[slipping], rtol=1e-7)


def test_stiction_holds_zero_slip_below_ks_and_plain_coulomb_slips():
    # Step 1.3 asks u/c = 1.3 at t = 0: above K = 1, below K_s = 1.5.
    base = Case(x_r=1.3, duration=10.0)
    stuck = simulate(base.replace(friction=Coulomb(stiction=1.5)))
    assert np.max(np.abs(stuck.v_s)) == 0.0
    slipped = simulate(base.replace(friction=Coulomb(stiction=1.0)))
    assert np.max(slipped.v_s) > 1e-3


def test_observer_error_decays_when_its_friction_matches():
    # ė = −(c + K2)(a(v_s) − a(v̂_s)) with a increasing: |e| never grows, and decays.
    plant = PlantParams(c=1.5)
    fr = SoftCoulomb(sharpness=5.0)
    obs = SlipObserver(friction=fr, K1=0.3, K2=1.0, c=plant.c)
    loop = ClosedLoop(fr, SlipController(u_max=5.0), obs, c=plant.c, x_r=3.0)
    y0 = loop.y0(1)[0]
    y0[-1] = obs.w0(0.0, 0.0, v_s_hat=0.4)  # start with a wrong estimate
    t = np.linspace(0, 6, 601)
    y = integrate(loop, t, y0, max_step=0.01)
    e = np.abs(y[2] - loop.drive(t, y.T)[1])
    assert e[0] == pytest.approx(0.4)
    assert np.all(np.diff(e) <= 1e-9)  # monotone up to the solver's tolerance
    assert e[-1] < 1e-6


def test_paper_pd_small_step_converges_large_step_diverges():
    pd = Case(friction=SoftCoulomb(), duration=40.0)  # c = 1, g·μmax = 1, G1 = 1, G2 = 1.414
    assert outcome(simulate(pd.replace(x_r=1.0))) == "converged"  # Figure 5
    assert outcome(simulate(pd.replace(x_r=5.0))) == "diverged"  # beyond Figure 6's step
    assert outcome(simulate(pd.replace(x_r=5.0, friction=Coulomb()))) == "diverged"


@pytest.mark.parametrize("u_max", [None, 10.0])
def test_paper_slip_feedback_converges_at_step_50(u_max):
    case = Case(
        friction=Coulomb(),
        controller=SlipController(G1=1, G2=4, G3=25, u_max=u_max),
        x_r=50.0,
        duration=80.0,
    )
    assert outcome(simulate(case)) == "converged"  # Figure 7


@pytest.mark.slow
def test_paper_observer_underestimate_converges_overestimate_does_not():
    base = Case.from_specs(
        friction="soft-coulomb", controller="slip", u_max=10.0, x_r=50.0, duration=60.0
    )
    for scale in (0.5, 0.8):  # Figure 8: underestimated friction level
        case = base.replace(observer=SlipObserver(SoftCoulomb(level=scale), c=1.0))
        assert outcome(simulate(case)) == "converged", scale
    over = base.replace(observer=SlipObserver(SoftCoulomb(level=2.0), c=1.0))
    assert outcome(simulate(over)) == "diverged"


def test_runaway_raises_instead_of_returning_garbage():
    # Positive slip feedback (G3 < 0): v̇_s ≈ 5 v_s grows past the 1e8 bound within seconds.
    case = Case(
        friction=SoftCoulomb(),
        controller=SlipController(G1=1.0, G2=0.0, G3=-5.0),
        x_r=1.0,
        duration=60.0,
        output_dt=0.1,
    )
    with pytest.raises(Diverged, match="ran away"):
        simulate(case)


@pytest.mark.parametrize("stiction", [1.0, 1.2])
def test_analytic_coulomb_follows_the_exact_event_driven_loop(stiction):
    # Step 3.1: slide, reversal, slide, stick (tests/reference_coulomb.py integrates it
    # exactly). The engine's regularized Coulomb (stick_rate k, band eps) is first order in
    # 1/k and eps: the error drops 100× from (1e4, 1e-4) to (1e6, 1e-6). Bounds: measured
    # 9.3e-4 (stiction 1) and 1.7e-3 (1.2) at the defaults, +30 %.
    from reference_coulomb import CoulombLoop

    ref = CoulombLoop(x_r=3.1, Ks=stiction)
    phases, out = ref.run(30.0)
    assert [p.sigma for p in phases] == [1, -1, 1, 0] and out == "converged"
    errors = []
    for k, eps in ((1e4, 1e-4), (1e6, 1e-6)):
        traj = simulate(
            Case(x_r=3.1, duration=30.0, friction=Coulomb(stiction=stiction, stick_rate=k, eps=eps))
        )
        x_ref = ref.sample(phases, traj.t)[0]
        errors.append(np.max(np.abs(traj.x - x_ref)))
    assert errors[0] < (1.2e-3 if stiction == 1.0 else 2.2e-3)
    assert 80 < errors[0] / errors[1] < 120


# Slip reversals in each case below: LuGre and friedland 2, reset-integrator 4 (step 3.5,
# law 18, 30 s, growing oscillation). Recommended options for the analytic engine, passed
# explicitly: LSODA, max_step = the output interval (0.01 s), atol 1e-10, rtol 1e-8.
RECOMMENDED = {"method": "LSODA", "max_step": 0.01, "rtol": 1e-8, "atol": 1e-10}


@pytest.mark.slow
@pytest.mark.parametrize(
    "friction,x_r,bound",
    [(LuGre(), 3.0, 1e-6), (LuGreServo(), 3.5, 1e-6), (FriedlandHysteresis(), 3.5, 2e-6)],
    ids=lambda p: getattr(p, "name", ""),
)
def test_dynamic_friction_closed_loop_agrees_with_radau(friction, x_r, bound):
    # Second method: Radau (implicit Runge-Kutta, not a multistep method like LSODA's BDF),
    # rtol 1e-10, max_step 0.01 s. Measured in x [m]: 2.1e-8 (the wheel's LuGre), 7.3e-8 (the
    # 1995 servo set), 5.1e-7 (friedland). A growing orbit multiplies differences by about 3
    # per half period, so the wheel's LuGre (critical step 3.27) runs at 3.0, where its
    # orbit decays (4 slip reversals at 3.5 too, but it diverges to 25 m and the two methods
    # differ by 4.7e-6 m: the same local error, amplified). The servo set's boundary is 6.15.
    case = Case(friction=friction, x_r=x_r, duration=30.0)
    a = simulate(case, **RECOMMENDED)
    b = simulate(case, method="Radau", max_step=0.01, rtol=1e-10, atol=1e-13)
    reversals = np.sum(np.diff(np.sign(a.v_s[np.abs(a.v_s) > 1e-3])) != 0)
    assert reversals >= 2
    assert np.max(np.abs(a.x - b.x)) < bound


@pytest.mark.slow
def test_reset_integrator_closed_loop_agrees_with_ten_times_smaller_steps():
    # Radau and BDF are no second method here: at the held/released switch of the reset
    # integrator (a discontinuous ż) Radau at max_step 0.01 s and BDF at 0.003 s take the
    # wrong branch (x off by 1.8 m and 0.28 m), while LSODA, BDF at 0.001 s and the
    # fixed-step ROS2 batch engine (converging as its step shrinks) agree. So the check is
    # LSODA against itself at 10× smaller steps and 100× tighter tolerances: measured 1.7e-5 m.
    case = Case(friction=ResetIntegrator(), x_r=3.5, duration=30.0)
    a = simulate(case, **RECOMMENDED)
    b = simulate(case, method="LSODA", max_step=1e-3, rtol=1e-10, atol=1e-13)
    reversals = np.sum(np.diff(np.sign(a.v_s[np.abs(a.v_s) > 1e-3])) != 0)
    assert reversals >= 4
    assert np.max(np.abs(a.x - b.x)) < 5e-5
