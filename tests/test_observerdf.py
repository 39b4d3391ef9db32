"""The describing-function prediction of the observer boundary (mjtraction.analysis.observerdf)."""

import dataclasses
import math

import numpy as np
import pytest

from mjtraction import SoftCoulomb
from mjtraction.analysis.describing import characteristic_polynomial, describing_function, outcome
from mjtraction.analysis.observerdf import (
    observer_boundary_prediction,
    observer_characteristic,
    observer_limit_cycle,
    observer_loop_matrix,
)
from mjtraction.control.laws import PDController
from mjtraction.engines import simulate
from mjtraction.studies.atlas import atlas_case

CASE = atlas_case("observer", 0.01)


def _observer(scale):
    return dataclasses.replace(CASE.observer, friction=SoftCoulomb(level=scale, sharpness=100.0))


def test_characteristic_is_the_loop_matrix_polynomial_and_factors_in_the_known_limits():
    p, k, o = CASE.plant, CASE.controller, CASE.observer
    for n1, n2 in [(0.1, 3.0), (2.0, 0.5), (50.0, 120.0)]:
        coef = observer_characteristic(n1, n2, p, k, o)
        # eigenvalues of the state matrix written from the ODEs, independently of the algebra
        np.testing.assert_allclose(coef, np.poly(observer_loop_matrix(n1, n2, p, k, o)), rtol=1e-10)
        # G3 = 0: law (18)'s cubic (analysis.characteristic_polynomial) times λ + (c + K2) N2
        k18 = dataclasses.replace(k, G3=0.0)
        want = np.polymul(
            characteristic_polynomial(n1, p, PDController(G1=k.G1, G2=k.G2)),
            [1.0, (o.c + o.K2) * n2],
        )
        np.testing.assert_allclose(observer_characteristic(n1, n2, p, k18, o), want, rtol=1e-12)
        # N2 = N1 (matched observer): law (22)'s cubic times the error's λ + (c + K2) N1
        want = np.polymul(characteristic_polynomial(n1, p, k), [1.0, (o.c + o.K2) * n1])
        np.testing.assert_allclose(observer_characteristic(n1, n1, p, k, o), want, rtol=1e-12)


@pytest.mark.parametrize("B", [1e-3, 0.0131, 0.23, 5.0])
def test_observer_friction_df_matches_a_uniform_grid_fourier_coefficient(B):
    # â = 2 tanh(100 v̂_s): first sine coefficient on 2^16 uniform nodes (spectral accuracy
    # for a smooth periodic integrand), independent of the quadrature in describing_function
    model = _observer(2.0).friction
    th = np.linspace(0.0, 2 * np.pi, 1 << 16, endpoint=False)
    b1 = 2.0 * np.mean(2.0 * np.tanh(100.0 * B * np.sin(th)) * np.sin(th))
    assert describing_function(model, B).real.item() == pytest.approx(b1 / B, rel=1e-9)


def test_cycle_is_a_mode_of_the_quasi_linear_loop():
    (cyc,) = observer_limit_cycle(CASE.plant, CASE.controller, _observer(2.0), CASE.friction)
    m = observer_loop_matrix(cyc.N1, cyc.N2, CASE.plant, CASE.controller, _observer(2.0))
    lam, vec = np.linalg.eig(m)
    i = int(np.argmin(np.abs(lam - 1j * cyc.omega)))
    assert abs(lam[i] - 1j * cyc.omega) < 1e-8 * cyc.omega  # roots ±jω
    # the amplitudes are those of the mode's eigenvector (estimate / slip)
    assert abs(vec[3, i] / vec[2, i]) == pytest.approx(cyc.B / cyc.A, rel=1e-8)
    assert np.angle(vec[3, i] / vec[2, i]) == pytest.approx(cyc.phase, abs=1e-8)
    assert cyc.N1 == pytest.approx(describing_function(CASE.friction, cyc.A).real.item())


def test_no_boundary_as_the_overestimate_goes_to_one_and_it_falls_with_the_overestimate():
    for s in (1.0, 1.05):  # matched or nearly: no first-harmonic limit cycle up to 1e4 m/s
        assert (
            observer_boundary_prediction(CASE.plant, CASE.controller, _observer(s), CASE.friction)
            == math.inf
        )
    steps = [
        observer_boundary_prediction(CASE.plant, CASE.controller, _observer(s), CASE.friction)
        for s in (1.1, 1.25, 1.5, 2.0, 3.0)
    ]
    assert all(np.isfinite(steps)) and np.all(np.diff(steps) < 0)
    assert steps[0] > 10 * steps[-1]


def test_bad_input_names_the_parameter():
    with pytest.raises(ValueError, match="controller"):
        observer_boundary_prediction(
            CASE.plant, PDController(G1=1.0, G2=1.4), CASE.observer, CASE.friction
        )
    with pytest.raises(ValueError, match="amplitudes"):
        observer_limit_cycle(
            CASE.plant, CASE.controller, CASE.observer, CASE.friction, amplitudes=[1.0, -1.0]
        )


@pytest.mark.parametrize("scale", [2.0, 3.0])
def test_prediction_is_a_lower_estimate_within_the_measured_factor(scale):
    # Measured (docs/analysis.md): simulated boundary / predicted = 2.97 at 2x, 1.88 at 3x,
    # 3.66 at 1.5x (growing toward 1x). So at 2x and 3x the predicted step converges and
    # 3.5x it does not: the 2x ratio plus a margin, a statement of the DF's measured
    # (poor) accuracy here, not a bound.
    case = CASE.replace(observer=_observer(scale))
    xp = observer_boundary_prediction(case.plant, case.controller, case.observer, case.friction)
    assert outcome(simulate(case.replace(x_r=xp), "analytic")) == "converged"
    assert outcome(simulate(case.replace(x_r=3.5 * xp), "analytic")) != "converged"
