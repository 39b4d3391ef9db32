"""N(A, ω) of dynamic friction by harmonic balance, the slip loop G(jω), and limit cycles."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from mjtraction.analysis.describing import (
    characteristic_polynomial,
    critical_gain,
    describing_function,
    limit_cycle_frequency,
)
from mjtraction.analysis.harmonic import PhaseGrid, harmonic_balance, slip_loop_response
from mjtraction.analysis.limitcycle import nyquist_loci, plot_nyquist_loci, predict_limit_cycle
from mjtraction.control.laws import PDController, SlipController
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

pytestmark = pytest.mark.slow  # long simulations or subprocesses: not in -m 'not slow'


def brute_force_df(model, amp, omega, periods):
    """N(A, ω) by Radau on ż = γ(A sin ωt, z) from rest, the Fourier integrals as two more
    states over the last period; each half period is its own solve, so no step straddles
    the |v_s| kink at the slip's zeros."""

    def rhs(t, y):
        v = np.array(amp * math.sin(omega * t))
        z = np.array([y[0]])
        f = float(model.force(v, z))
        return [float(model.dz(v, z)[0]), f * math.sin(omega * t), f * math.cos(omega * t)]

    half = math.pi / omega
    y = np.zeros(3)
    for k in range(2 * periods):
        if k == 2 * (periods - 1):
            y[1:] = 0.0  # integrate the harmonics over the last period only
        sol = solve_ivp(
            rhs,
            (k * half, (k + 1) * half),
            y,
            method="Radau",
            rtol=1e-11,
            atol=[1e-16, 1e-14, 1e-14],
        )
        assert sol.status == 0, sol.message
        y = sol.y[:, -1].copy()
    return (y[1] + 1j * y[2]) * (omega / math.pi) / amp


LUGRE_GRID = [(0.003, 10.0), (0.01, 1.0), (1.0, 1.0), (1.0, 100.0)]


def test_lugre_matches_brute_force_simulation():
    # Three periods: LuGre forgets its state within a half period (rate σ0|v_s|/g >= 1e2 1/s
    # over most of it), so the last period is periodic to rounding.
    model = LuGre()
    amps, oms = (np.array(c) for c in zip(*LUGRE_GRID, strict=True))
    ours = describing_function(model, amps, oms)
    ref = np.array([brute_force_df(model, a, w, periods=3) for a, w in LUGRE_GRID])
    # Measured |ΔN|/|N| <= 3e-7 (the march is second order on ~18k nodes; Radau at 1e-11).
    # 1e-5 leaves margin for platforms and is 100× tighter than the 1e-3.
    np.testing.assert_array_less(np.abs(ours - ref) / np.abs(ref), 1e-5)
    assert np.all(np.abs(ours.imag) > 1e-4 * np.abs(ours.real))  # a real phase lag, not 0


def test_friedland_matches_brute_force_simulation():
    # eq. (9) forgets at rate K: 5 periods at ω = 1 leave e^{-2·2π·4} < 1e-21 of the start
    # in the last one.
    model = FriedlandHysteresis(K=2.0)
    a, w = 1.0, 1.0
    ref = brute_force_df(model, a, w, periods=5)
    ours = complex(describing_function(model, a, w))
    # Measured 1e-5: the tanh(K z/eps) switch (eps = 1e-3) falls between uniform nodes;
    # the grid refinement below shows it converges to the reference.
    assert abs(ours - ref) / abs(ref) < 3e-5
    fine = complex(harmonic_balance(model, a, w, grid=PhaseGrid(16384, 1.001)).N)
    assert abs(fine - ref) < abs(ours - ref)
    assert -ref.imag > 0.1 * ref.real  # K = 2 lags a lot at ω = 1: the test sees it


def reset_integrator_df(model, amp, omega):
    """Closed form (derived in docs/analysis.md) for the saturating and presliding regimes."""
    L, s, d, zm = model.level, model.stiction, model.damping, model.z_max
    p = amp / (omega * zm)
    if p <= 1.0:  # never reaches ±z_max: the linear element a = L(s z/z_max + d ż)
        return L * (d - 1j * s / (omega * zm))
    tr = math.acos(1.0 - 2.0 / p)
    sin_int = s * ((p - 1) * (1 - math.cos(tr)) - p * math.sin(tr) ** 2 / 2)
    sin_int += d * amp * (tr / 2 - math.sin(2 * tr) / 4) + (1 + math.cos(tr))
    cos_int = s * ((p - 1) * math.sin(tr) - p * (tr / 2 + math.sin(2 * tr) / 4))
    cos_int += d * amp * math.sin(tr) ** 2 / 2 - math.sin(tr)
    return 2 * L * (sin_int + 1j * cos_int) / (math.pi * amp)


@pytest.mark.parametrize(
    ("amp", "omega"), [(1.0, 1.0), (0.05, 30.0), (2.0, 1e3), (1e-6, 1.0), (1e-4, 30.0)]
)
def test_reset_integrator_matches_closed_form(amp, omega):
    model = ResetIntegrator(level=1.3)
    ours = complex(describing_function(model, amp, omega))
    ref = reset_integrator_df(model, amp, omega)
    # The force jumps (stiction boost and damping drop out) where z reaches z_max; the march
    # sub-steps that interval 256-fold. Measured <= 9.3e-7 (at ω = 1e3, where the damping
    # jump is 90× the level); 1e-4 without the sub-steps.
    assert abs(ours - ref) / abs(ref) < 3e-6


@pytest.mark.parametrize("amp", [1.0, 3.0])
@pytest.mark.parametrize(
    ("model", "omega_of"),
    [
        # LuGre: after each reversal z crosses ±g/σ0 in presliding, ∫v dt = Aωt²/2 = 2g/σ0,
        # a phase window θ_p = sqrt(4 g ω/(σ0 A)) where the force is not the static curve:
        # |ΔN|/N ~ θ_p (measured 0.7 θ_p). θ_p = 5e-7 at this ω (g <= stiction).
        (LuGre(), lambda m, a: 6.25e-14 * m.sigma0 * a / m.stiction),
        # eq. (9): K z lags v_s by ω/K rad; ω/K = 1e-7.
        (FriedlandHysteresis(), lambda m, a: 1e-7 * m.K),
        # reset integrator: z crosses 2 z_max in θ_r = sqrt(4 z_max ω/A) (measured
        # |ΔN|/N = 0.75 θ_r); θ_r = 5e-7.
        (ResetIntegrator(), lambda m, a: 6.25e-14 * a / m.z_max),
    ],
    ids=["lugre", "friedland", "reset"],
)
def test_static_limit(model, omega_of, amp):
    dyn = complex(describing_function(model, amp, omega_of(model, amp)))
    static = complex(describing_function(model, amp))
    # With the phase windows above the deviation is <= 4e-7; the march itself is exact in
    # the quasi-static limit (first-order hold, see harmonic.py), to 2e-7 on eq. (8)'s tanh.
    assert abs(dyn - static) / abs(static) < 1e-6


def test_dynamic_grid_is_vectorized_and_shaped():
    model = LuGre()
    amps = np.array([0.1, 1.0, 3.0])[:, None]
    oms = np.array([0.5, 5.0])
    grid = describing_function(model, amps, oms)
    assert grid.shape == (3, 2) and grid.dtype == complex
    one = complex(describing_function(model, 1.0, 5.0))
    assert grid[1, 1] == pytest.approx(one, rel=1e-12, abs=0)  # same march, lane by lane


@pytest.mark.parametrize("model", [Coulomb(), SoftCoulomb(sharpness=5.0), Hysteresis()])
def test_static_models_give_static_n_at_every_omega(model):
    amps = np.array([0.2, 1.0, 4.0])
    static = describing_function(model, amps)
    both = describing_function(model, amps[:, None], np.array([0.1, 1.0, 100.0]))
    assert both.shape == (3, 3)
    np.testing.assert_array_equal(both, np.repeat(static[:, None], 3, axis=1))


def test_bad_inputs():
    with pytest.raises(ValueError, match="omega"):
        describing_function(LuGre(), 1.0, 0.0)
    with pytest.raises(ValueError, match="omega"):
        describing_function(Coulomb(), 1.0, np.nan)
    with pytest.raises(ValueError, match="broadcast"):
        describing_function(LuGre(), [1.0, 2.0], [1.0, 2.0, 3.0])
    with pytest.raises(TypeError, match="adhesion"):
        describing_function(Adhesion(), 1.0, 1.0)
    with pytest.raises(ValueError, match="one state"):
        harmonic_balance(Coulomb(), 1.0, 1.0)
    with pytest.raises(ValueError, match="ratio"):
        PhaseGrid(ratio=1.0)


# --------------------------------------------------------------------------- slip loop
@pytest.mark.parametrize(
    "controller", [PDController(), SlipController(), SlipController(G2=1.414, G3=0.2)]
)
def test_slip_loop_closes_to_the_characteristic_polynomial(controller):
    plant = PlantParams(c=1.7)
    w = np.array([0.3, 1.0, 4.0])
    s = 1j * w
    g3 = getattr(controller, "G3", 0.0)
    for n in (0.3, 2.0):
        lhs = 1 + slip_loop_response(plant, controller, w) * n
        rhs = np.polyval(characteristic_polynomial(n, plant, controller), s) / (s**2 * (s + g3))
        np.testing.assert_allclose(lhs, rhs, rtol=1e-13)


def test_coulomb_limit_cycle_is_eqs_20_21():
    plant, ctrl = PlantParams(c=1.3), PDController(G1=1.2, G2=2.0)
    lc = predict_limit_cycle(Coulomb(level=0.8), plant, ctrl)
    assert lc is not None
    # closed forms: N(A) = 4K/(πA) = G1/(c G2) and Ω = √(G1/c)
    assert lc.amplitude == pytest.approx(4 * 0.8 * 1.3 * 2.0 / (math.pi * 1.2), rel=1e-9)
    assert lc.omega == pytest.approx(math.sqrt(1.2 / 1.3), rel=1e-9)
    assert lc.N.real == pytest.approx(critical_gain(plant, ctrl), rel=1e-9)


def test_reset_integrator_limit_cycle_matches_closed_form_solve():
    # An independent solve: fsolve on the closed-form N of the reset integrator.
    # a soft presliding spring (z_max = 1 cm, no damping): the hold lags by θ_r = 0.15 rad
    model = ResetIntegrator(z_max=1e-2, damping=0.0)
    plant, ctrl = PlantParams(), PDController()

    def eqs(u):
        a, w = np.exp(u)
        r = 1 + slip_loop_response(plant, ctrl, w) * reset_integrator_df(model, a, w)
        return [r.real, r.imag]

    u = fsolve(eqs, np.log([1.8, 1.0]), xtol=1e-13)
    lc = predict_limit_cycle(model, plant, ctrl)
    assert lc is not None and lc.residual < 1e-10
    # N agrees with the closed form to 1e-6 (test above) and ∂(GN)/∂(log A, log ω) is O(1):
    # measured 1e-7
    np.testing.assert_allclose([lc.amplitude, lc.omega], np.exp(u), rtol=1e-6)
    assert abs(lc.omega - limit_cycle_frequency(plant, ctrl)) > 1e-3  # dynamics moved it


def test_no_limit_cycle_for_law_22_at_the_paper_gains():
    assert predict_limit_cycle(Coulomb(), PlantParams(), SlipController()) is None


def test_nyquist_figure_from_data():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    model = FriedlandHysteresis(K=2.0)
    plant, ctrl = PlantParams(), PDController()
    data = nyquist_loci(
        model, plant, ctrl, np.geomspace(0.5, 5, 8), [1.0, 1.5], np.geomspace(0.3, 5, 50)
    )
    assert data.loci.shape == (2, 8)
    np.testing.assert_allclose(
        data.loci, -1 / describing_function(model, data.amplitudes[None], data.locus_omega[:, None])
    )
    fig, ax = plt.subplots()
    assert plot_nyquist_loci(data, ax=ax) is fig
    assert len(ax.lines) >= 3
    plt.close(fig)
