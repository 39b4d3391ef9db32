"""Describing functions, the stability criteria (19)-(23) and the critical-step search."""

import math

import control
import numpy as np
import pytest

from mjtraction import Case, simulate
from mjtraction.analysis import (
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
)
from mjtraction.closedloop import ClosedLoop
from mjtraction.friction import (
    Adhesion,
    Coulomb,
    FriedlandHysteresis,
    Hysteresis,
    LuGre,
    ResetIntegrator,
    SoftCoulomb,
)
from mjtraction.laws import PDController, SlipController
from mjtraction.params import PlantParams

A = np.array([0.05, 0.3, 1.0, 3.0])


def test_coulomb_describing_function_closed_form():
    np.testing.assert_allclose(
        describing_function(Coulomb(level=1.7), A).real, 4 * 1.7 / (np.pi * A), rtol=1e-10
    )


@pytest.mark.parametrize(
    "model",
    [
        Coulomb(),
        SoftCoulomb(sharpness=5.0),
        SoftCoulomb(),
        LuGre(),
        FriedlandHysteresis(),
        ResetIntegrator(),
    ],
    ids=lambda m: m.name,
)
def test_describing_function_matches_python_control(model):
    ours = describing_function(model, A)
    theirs = control.describing_function(
        lambda x: float(model.sliding(np.array(x))), A, num_points=10000
    )
    # python-control integrates on a fixed grid: at a sign discontinuity its relative error
    # is about 1.6/num_points = 1.6e-4; smooth models agree to rounding.
    np.testing.assert_allclose(ours.real, np.real(theirs), rtol=1e-3)
    assert np.all(ours.imag == 0)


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
    np.testing.assert_array_equal(
        outcome_arrays(t, x, 1.0), ["converged", "diverged", "undecided", "diverged"]
    )


def test_critical_step_brackets_the_boundary():
    case = Case(friction=SoftCoulomb(), duration=60.0)
    crit = critical_step(case, rtol=2e-3, progress=False)
    # Independent check by direct simulation on both sides of the returned value.
    assert outcome(simulate(case.replace(x_r=crit))) == "converged"
    assert outcome(simulate(case.replace(x_r=crit * 1.01))) != "converged"
    # The paper calls 3.1 "slightly too large"; our boundary is within 10 % of that.
    assert abs(crit - 3.1) / 3.1 < 0.1
