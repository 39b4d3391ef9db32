"""Proved stability regions: sectors, circle/Popov tests, LMI certificates, and the Done-when
check that no simulated divergence (either engine) falls inside a region labelled proved."""

import math

import control
import numpy as np
import pytest

from mjtraction import Case
from mjtraction.analysis.absolute import (
    Sector,
    frequency_test,
    friction_sector,
    popov_margin,
    slip_system,
)
from mjtraction.analysis.describing import critical_gain, outcome_arrays
from mjtraction.analysis.interop import slip_loop_tf
from mjtraction.analysis.regions import lmi_matrix, prove_step, solve_lmi, verify
from mjtraction.analysis.sliploop import SlipLoop, slip_loop
from mjtraction.control.laws import PDController, SlipController, TorqueController
from mjtraction.engines import simulate, simulate_batch
from mjtraction.friction import Coulomb, Hysteresis, LuGre, SoftCoulomb
from mjtraction.params import PlantParams
from mjtraction.studies.provedmap import plot_proved_region, predicted_step, proved_steps
from mjtraction.studies.sweep.grid import apply_params

# ------------------------------------------------------------------ textbook cases
G_TEXTBOOK = control.tf([1.0], [1.0, 2.0, 1.0])  # 1/(s + 1)²


def test_circle_criterion_textbook_closed_form():
    """G = 1/(s+1)², sector [0, k]: Re G(jω) = (1 − ω²)/(1 + ω²)² has its minimum −1/8 at
    ω² = 3 (derivative (ω² − 3)/(1 + ω²)³), so the circle criterion holds iff k < 8."""
    for k, holds in ((7.9, True), (8.1, False)):
        m, w, hurwitz = popov_margin(G_TEXTBOOK, Sector(0.0, k), 0.0)
        assert hurwitz
        assert (m > 0) is holds
    # the minimum is found where the closed form puts it (grid spacing 0.5 %)
    _, w, _ = popov_margin(G_TEXTBOOK, Sector(0.0, 8.1), 0.0)
    assert w == pytest.approx(math.sqrt(3.0), rel=5e-3)


def test_popov_criterion_textbook_closed_form():
    """Re[(1 + jωq) G(jω)] = (1 + (2q − 1)ω²)/(1 + ω²)² >= 0 for all ω iff q >= 1/2:
    Popov proves any sector [0, k] (Aizerman holds for this G) where the circle fails."""
    big = Sector(0.0, 1e6)
    assert popov_margin(G_TEXTBOOK, big, 0.0)[0] < 0
    assert popov_margin(G_TEXTBOOK, big, 0.5)[0] > 0
    assert popov_margin(G_TEXTBOOK, big, 0.45)[0] < 0  # the q < 1/2 side fails at large ω


def test_transformed_loop_is_hurwitz_exactly_beyond_the_describing_function_gain():
    """G_T = G/(1 + k1 G) has the characteristic polynomial of eq. (19)/(22) at N = k1:
    Hurwitz iff k1 > N* = (G1/G2 − G3)/c (Routh), the describing function's boundary."""
    plant = PlantParams(c=1.3)
    for ctrl in (PDController(G1=1.0, G2=1.414), SlipController(G1=2.0, G2=1.0, G3=0.5)):
        loop = slip_loop(plant, ctrl)
        n_star = critical_gain(plant, ctrl)
        for f, hurwitz in ((1.001, True), (0.999, False)):
            assert popov_margin(slip_system(loop), Sector(n_star * f, 1e3))[2] is hurwitz


def test_lure_form_is_the_slip_loop_of_interop():
    """The Lur'e linear part G = C(sI − A)⁻¹(−B) is interop's slip loop transfer function."""
    plant = PlantParams(c=1.7)
    for ctrl in (PDController(G1=1.2, G2=0.8), SlipController()):
        g = slip_system(slip_loop(plant, ctrl), 0.0)
        ref = slip_loop_tf(plant, ctrl)
        w = np.geomspace(0.01, 100, 50)
        a = np.asarray(g.frequency_response(w).complex).ravel()
        b = np.asarray(ref.frequency_response(w).complex).ravel()
        np.testing.assert_allclose(a, b, rtol=1e-10)


def _numpy_margin(loop: SlipLoop, sector: Sector, q: float, omega) -> float:
    """The Popov margin re-evaluated from the state-space matrices with plain NumPy."""
    A = loop.transformed(sector.lower)
    B, C = -loop.B_a, loop.C_a
    g = np.array([C @ np.linalg.solve(1j * w * np.eye(3) - A, B) for w in omega])
    z = (1 + 1j * omega * q) * g
    inv = 0.0 if math.isinf(sector.upper) else 1.0 / sector.width
    return float(np.min((inv + z.real) / (inv + np.abs(z))))


@pytest.mark.parametrize("friction", [Coulomb(), SoftCoulomb()], ids=lambda f: f.name)
def test_frequency_certificate_rechecked_on_a_fine_grid(friction):
    """The Popov inequality of the certificate, re-evaluated on 20 000 frequencies from the
    matrices (NumPy, no python-control): positive, and the minimum agrees with the
    4001-point python-control scan to the scan's resolution."""
    loop = slip_loop(PlantParams(), PDController())
    sector = friction_sector(friction, 1.0)
    cert = frequency_test(loop, sector, "popov")
    assert cert.holds and cert.q > 0
    fine = _numpy_margin(loop, sector, cert.q, np.geomspace(1e-4, 1e4, 20_000))
    assert fine > 0
    assert fine == pytest.approx(cert.margin, abs=2e-4)


def test_sector_closed_forms_and_refusals():
    K = 0.8
    s = friction_sector(SoftCoulomb(level=K, sharpness=50.0), 0.2)
    assert (s.lower, s.upper) == (K * math.tanh(10.0) / 0.2, K * 50.0)
    v = np.linspace(-0.2, 0.2, 4001)[np.abs(np.linspace(-0.2, 0.2, 4001)) > 0]
    ratio = SoftCoulomb(level=K, sharpness=50.0).sliding(v) / v
    assert ratio.min() >= s.lower * (1 - 1e-12) and ratio.max() <= s.upper
    assert friction_sector(Coulomb(level=K), 2.0).lower == K / 2.0
    h = Hysteresis()
    hs = friction_sector(h, 0.3)
    lo, _ = h.branches(np.linspace(1e-6, 0.3, 3000))
    assert np.all(lo / np.linspace(1e-6, 0.3, 3000) >= hs.lower * (1 - 1e-12))
    assert not hs.memoryless and math.isinf(hs.upper)
    with pytest.raises(ValueError, match="lugre"):
        friction_sector(LuGre(), 1.0)
    with pytest.raises(ValueError, match="v_max"):
        friction_sector(Coulomb(), -1.0)
    with pytest.raises(ValueError, match="upper"):
        Sector(1.0, 0.5)
    with pytest.raises(ValueError, match="controller"):
        slip_loop(PlantParams(), TorqueController())
    with pytest.raises(ValueError, match="Popov"):
        frequency_test(slip_loop(PlantParams(), PDController()), hs, "popov")
    loop = slip_loop(PlantParams(), PDController(u_max=10.0))
    with pytest.raises(ValueError, match="u_range"):
        solve_lmi(loop, friction_sector(Coulomb(), 1.0), 5.0)


def _k_spr(c: float, G1: float, G2: float) -> float:
    """The least k1 making G_T of law (18) strictly positive real, in closed form.

    G_T = N/(s³ + k N) with N = c s² + G2 s + G1 (G3 = 0); Re[N(jω) D(jω)*] = k|N|² − G2 ω⁴,
    so Re G_T > 0 at every ω iff k > G2 / min_x [(c − G1 x)² + G2² x] (x = 1/ω² >= 0): the
    minimum is c² at x = 0 when G2² >= 2 G1 c, else G2² c/G1 − G2⁴/(4 G1²) at
    x = (2 G1 c − G2²)/(2 G1²). (The limit ω² Re G_T = k c² − G2 is the x = 0 end.)"""
    if G2 * G2 >= 2 * G1 * c:
        return G2 / c**2
    return 4 * G1**2 / (G2 * (4 * G1 * c - G2 * G2))


@pytest.mark.parametrize(
    ("c", "G1", "G2"), [(1.0, 1.0, 1.414), (1.0, 1.0, 0.8), (2.0, 1.0, 2.5), (1.0, 2.0, 1.0)]
)
@pytest.mark.parametrize("friction", [Coulomb(), Hysteresis()], ids=lambda f: f.name)
def test_non_strict_circle_criterion_holds_exactly_beyond_the_closed_form(friction, c, G1, G2):
    """The unbounded sector [k1(V), ∞] of Coulomb (k1 = K/V) and hysteresis
    (k1 = K e^{1 − V/v_p}/v_p): the non-strict circle criterion holds iff k1 > k_spr (closed
    form above), in the frequency domain and as a verified LMI certificate; checked 0.3 %
    either side of the V where k1(V) = k_spr (the LMI's feasibility is sharp to the solver's
    tolerance, about 1e-8 relative; 0.3 % keeps well clear of it)."""
    plant = PlantParams(c=c)
    loop = slip_loop(plant, PDController(G1=G1, G2=G2))
    k = _k_spr(c, G1, G2)
    K = friction.level
    if isinstance(friction, Coulomb):
        v_star = K / k
    else:
        v_star = friction.v_peak * (1.0 - math.log(k * friction.v_peak / K))
    for f, holds in ((0.997, True), (1.003, False)):
        sector = friction_sector(friction, f * v_star)
        assert (sector.lower > k) == holds
        assert frequency_test(loop, sector, "circle").holds == holds
        cert = solve_lmi(loop, sector, criterion="circle")
        assert (cert is not None) == holds
        if cert is not None:
            assert cert.spr and cert.residual < 1e-13 * np.abs(cert.P).max()
            # the equality the proof rests on, recomputed: P B_a + τ_a C_aᵀ ≈ 0
            r = cert.P @ loop.B_a + cert.tau[0] * loop.C_a
            assert np.abs(r).max() < 1e-13 * np.abs(cert.P).max()


def test_non_strict_circle_is_weaker_than_popov_on_coulomb():
    """Coulomb at the paper's gains (k_spr = 1.414): at V = 0.5 (k1 = 2) both criteria prove,
    at V = 1 (k1 = 1 < k_spr) only Popov does (its q c term makes the limit strict), and the
    circle's largest proved step is below Popov's."""
    plant, ctrl = PlantParams(), PDController()
    loop = slip_loop(plant, ctrl)
    for v, circle in ((0.5, True), (1.0, False)):
        sector = friction_sector(Coulomb(), v)
        assert frequency_test(loop, sector, "circle").holds == circle
        assert (solve_lmi(loop, sector, criterion="circle") is not None) == circle
        assert frequency_test(loop, sector, "popov").holds
        assert solve_lmi(loop, sector, criterion="popov") is not None
    c_cert = prove_step(plant, Coulomb(), ctrl, criterion="circle")
    p_cert = prove_step(plant, Coulomb(), ctrl, criterion="popov")
    assert 0.5 < c_cert.x_r_max < p_cert.x_r_max


def test_hysteresis_refuses_popov_but_proves_by_the_circle_criterion():
    hs = friction_sector(Hysteresis(), 0.2)
    loop = slip_loop(PlantParams(), PDController())
    with pytest.raises(ValueError, match="memoryless"):
        solve_lmi(loop, hs, criterion="popov")
    cert = prove_step(PlantParams(), Hysteresis(), PDController(), criterion="circle")
    assert cert is not None and cert.criterion == "circle" and cert.x_r_max > 0.5


@pytest.mark.parametrize("v_max", [0.4, 0.8, 1.2, 1.6, 2.5])
def test_kyp_lmi_feasible_where_the_frequency_test_holds(v_max):
    """KYP: for one nonlinearity the Popov LMI is feasible iff the frequency inequality
    holds for some q; the two are computed independently (Clarabel vs python-control)."""
    loop = slip_loop(PlantParams(), PDController())
    sector = friction_sector(SoftCoulomb(), v_max)
    freq = frequency_test(loop, sector, "popov").holds
    lmi = solve_lmi(loop, sector, criterion="popov") is not None
    assert freq == lmi
    assert freq is (v_max < 1.414)  # Hurwitz needs k1 = K/V > N* = G1/(c G2) = 1/1.414


def test_verify_rejects_a_tampered_certificate():
    case = Case.from_specs(friction="coulomb", controller="pd")
    cert = prove_step(case.plant, case.friction, case.controller)
    assert verify(cert) is not None
    M = lmi_matrix(cert.loop, cert.sector, cert.u_range, cert.P, cert.q, cert.tau)
    assert np.linalg.eigvalsh(M)[-1] < 0
    P = cert.P.copy()
    P[2, 2] *= -1
    assert verify(type(cert)(**{**cert.__dict__, "P": P})) is None
    assert verify(type(cert)(**{**cert.__dict__, "q": 50 * cert.q + 10})) is None


# ------------------------------------------------------------------ certificates on trajectories
@pytest.mark.parametrize(
    "spec",
    [
        dict(friction="soft-coulomb", controller="pd"),
        dict(friction="coulomb", controller="pd"),
        dict(friction="coulomb", controller="slip", u_max=10.0),
        dict(friction="hysteresis", controller="pd"),
        dict(friction="hysteresis", controller="slip", u_max=10.0),
    ],
    ids=["soft-pd", "coulomb-pd", "coulomb-slip-saturating", "hysteresis-pd", "hysteresis-slip"],
)
def test_lyapunov_function_decreases_along_the_simulated_run(spec):
    """At 0.98 of the proved step, the simulated run (analytic engine, per case, rtol 1e-10)
    stays in the slabs |v_s| <= V, |u_lin| <= U, and W(ξ(t)) never increases by more than
    the integration error (1e-7 relative); the run converges. The law-(22) case saturates
    (U > u_max) and still obeys the bound."""
    case = Case.from_specs(**spec, duration=60.0)
    criterion = "circle" if spec["friction"] == "hysteresis" else "popov"  # memory: circle
    cert = prove_step(case.plant, case.friction, case.controller, criterion=criterion)
    assert cert is not None and cert.x_r_max > 0.5
    case = case.replace(x_r=0.98 * cert.x_r_max)
    tr = simulate(case, "analytic", rtol=1e-10, atol=1e-12)
    e = tr.x - case.x_r
    loop = cert.loop
    y_u = -loop.G1 * e - loop.G2 * tr.v - loop.G3 * tr.v_s
    assert np.max(np.abs(tr.v_s)) <= cert.sector.v_max
    assert np.max(np.abs(y_u)) <= cert.u_range * (1 + 1e-9)
    if spec.get("u_max") and spec["friction"] == "coulomb":
        assert np.max(np.abs(y_u)) > loop.u_max  # the proof covers a saturating run
    w = cert.value(e, tr.v, tr.v_s, case.friction)
    assert w[0] <= cert.level * (1 + 1e-9)
    assert np.all(np.diff(w) <= 1e-7 * w[0])
    assert abs(e[-1]) < 1e-2 * case.x_r


# ------------------------------------------------------------------ Done-when: dense maps
def _map(base, axis, gains, steps, engine, **options):
    cases = [apply_params(base, {axis: g, "x_r": x}) for g in gains for x in steps]
    res = simulate_batch(cases, engine, **options)
    x_r = np.array([k.x_r for k in cases])
    return outcome_arrays(res.t, res.x, x_r).reshape(len(gains), len(steps))


@pytest.mark.parametrize("friction", ["coulomb", "soft-coulomb", "hysteresis"])
def test_no_analytic_divergence_inside_the_proved_region_of_law_18(friction):
    """Law (18), 12 G2 values × 40 steps (0.2..8 m) plus each row's proved step itself, on
    the batched analytic engine: every step inside the proved region converges, and the
    map does diverge outside it (the check could fail). Hysteresis (memory): the
    non-strict circle criterion."""
    base = Case.from_specs(friction=friction, controller="pd", duration=60.0)
    gains = np.linspace(0.5, 4.0, 12)
    criterion = "circle" if friction == "hysteresis" else "popov"
    proved = proved_steps(base, "controller.G2", gains, criterion=criterion)["x_r_max"].values
    assert np.all(proved > (0.3 if friction == "hysteresis" else 0.5))
    # hysteresis's proved steps are smaller: twice as many steps, so as many fall inside
    steps = np.linspace(0.1, 8.0, 80) if friction == "hysteresis" else np.linspace(0.2, 8.0, 40)
    out = _map(base, "controller.G2", gains, steps, "analytic")
    inside = steps[None, :] <= proved[:, None]
    assert inside.sum() > 50
    assert set(out[inside]) == {"converged"}
    assert (out[~inside] == "diverged").sum() > 100
    edge = [
        apply_params(base, {"controller.G2": g, "x_r": x})
        for g, x in zip(gains, proved, strict=True)
    ]
    r = simulate_batch(edge, "analytic")
    assert set(outcome_arrays(r.t, r.x, proved)) == {"converged"}


def test_no_analytic_divergence_inside_the_proved_region_of_law_22_with_saturation():
    """Law (22), |u| <= 10, over G3 × step: the proved steps (the torque limit reached,
    saturation as its own sector) converge; nothing of law (22) diverges, as the paper says."""
    base = Case.from_specs(friction="coulomb", controller="slip", u_max=10.0, duration=120.0)
    gains = np.array([2.0, 5.0, 10.0, 25.0])
    proved = proved_steps(base, "controller.G3", gains)["x_r_max"].values
    assert np.all(proved > 10.0)  # beyond u_max/G1: the saturating steps are proved too
    steps = np.linspace(1.0, 40.0, 14)
    out = _map(base, "controller.G3", gains, steps, "analytic")
    assert set(out[steps[None, :] <= proved[:, None]]) == {"converged"}


@pytest.mark.slow
def test_no_mujoco_divergence_inside_the_proved_region():
    """The same check on the MuJoCo cart (friction injected, 1 ms), coarser: 3 G2 × 4
    steps up to each row's proved step, and one step past the simulated boundary that
    does diverge."""
    base = Case.from_specs(friction="coulomb", controller="pd", duration=60.0, output_dt=0.01)
    gains = np.array([0.5, 1.414, 3.0])
    proved = proved_steps(base, "controller.G2", gains)["x_r_max"].values
    fractions = np.array([0.25, 0.5, 0.75, 1.0])
    cases = [
        apply_params(base, {"controller.G2": g, "x_r": f * p})
        for g, p in zip(gains, proved, strict=True)
        for f in fractions
    ]
    cases.append(apply_params(base, {"controller.G2": 1.414, "x_r": 4.0}))
    r = simulate_batch(cases, "mujoco")
    out = outcome_arrays(r.t, r.x, np.array([k.x_r for k in cases]))
    assert set(out[:-1]) == {"converged"}
    assert out[-1] == "diverged"


# ------------------------------------------------------------------ prediction and plot
def test_predicted_step_between_proved_and_simulated_at_the_paper_case():
    """Paper case (Coulomb, G1 = 1, G2 = 1.414): proved 1.36 m < predicted 2.21 m <
    simulated 3.281 m (critical step, README); the proved step is a lower bound."""
    case = Case.from_specs(friction="coulomb", controller="pd")
    cert = prove_step(case.plant, case.friction, case.controller)
    pred = predicted_step(case)
    assert 1.3 < cert.x_r_max < pred < 3.281
    assert pred == pytest.approx(2.205, rel=2e-3)
    assert predicted_step(Case.from_specs(controller="slip")) == math.inf


def test_plot_proved_region_labels():
    import xarray as xr

    from mjtraction.studies.provedmap import predicted_steps

    base = Case.from_specs(friction="coulomb", controller="pd")
    gains = np.array([1.0, 2.0, 3.0])
    steps = np.linspace(0.5, 6.0, 5)
    pr = proved_steps(base, "controller.G2", gains)
    outcomes = np.where(steps[None, :] < 1.5 * gains[:, None] + 1.0, "converged", "diverged")
    ds = xr.Dataset(
        {"outcome": (("controller.G2", "x_r"), outcomes)},
        coords={"controller.G2": gains, "x_r": steps},
    )
    fig = plot_proved_region(ds, pr, predicted_steps(base, "controller.G2", gains))
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any(label.startswith("proved") for label in labels)
    assert any(label.startswith("predicted") for label in labels)
    assert "simulated boundary" in labels
    with pytest.raises(ValueError, match="observer"):
        proved_steps(Case.from_specs(controller="slip", observer="coulomb"), "controller.G3", [1])


def test_missing_clarabel_names_it(monkeypatch):
    import builtins

    from mjtraction.analysis.regions import require_solver

    real = builtins.__import__

    def fake(name, *args, **kwargs):
        if name == "clarabel":
            raise ImportError("no clarabel")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake)
    with pytest.raises(ImportError, match=r"needs? clarabel.*pip install clarabel"):
        require_solver()


def test_cli_prove_prints_a_step_that_really_converges(capsys):
    """`mjtraction prove`: the printed bound is the certificate's; a run at 0.98 of it
    converges on the analytic engine (an independent check of the claim it prints)."""
    import re

    from mjtraction import Case, simulate
    from mjtraction.analysis.describing import outcome
    from mjtraction.cli import main

    assert main(["prove", "--step", "1"]) == 0
    out = capsys.readouterr().out
    bound = float(re.search(r"\|x_r\| <= ([0-9.]+) m", out).group(1))
    assert 1.0 < bound < 3.281  # below the simulated critical step (a bound, not the edge)
    assert "--step 1 is inside" in out
    run = simulate(Case.from_specs(x_r=0.98 * bound, duration=60.0))
    assert outcome(run) == "converged"
    assert main(["prove", "--friction", "lugre"]) == 2
    assert "no sector bound for lugre" in capsys.readouterr().err
