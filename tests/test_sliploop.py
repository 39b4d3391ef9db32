"""The linear slip loop, one object: its matrices, G(s), cubic and Routh test agree with
each other and with numerical linear algebra computed from the state space alone."""

import math

import numpy as np
import pytest

from mjtraction.analysis.sliploop import SlipLoop, slip_loop
from mjtraction.control.laws import PDController, SlipController, TorqueController
from mjtraction.params import PlantParams

LOOPS = [
    SlipLoop(c=2.0, G1=1.0, G2=2.0),  # law (18), the paper's gains
    SlipLoop(c=1.5, G1=3.0, G2=0.5, G3=4.0),  # law (22)
    SlipLoop(c=1.0, G1=10.0, G2=1.0, G3=0.2),  # law (22) with a boundary: G2 G3 < G1
]


@pytest.mark.parametrize("loop", LOOPS)
def test_the_cubic_is_the_characteristic_polynomial_of_the_closed_matrix(loop):
    for N in (0.05, 1.0, 37.0):
        # np.poly: the monic polynomial with A(N)'s eigenvalues as roots, from LAPACK's
        # eigenvalues; the round-off of a 3x3 eigen-solve is ~1e-13 relative.
        expected = np.real(np.poly(np.linalg.eigvals(loop.closed(N))))
        np.testing.assert_allclose(loop.characteristic(N), expected, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("loop", LOOPS)
def test_the_transfer_function_is_the_state_space_response(loop):
    # G(s) = C_a (sI − A)⁻¹ (−B_a): a = traction in, −v_s out (the sign of negative feedback)
    for w in (0.01, 0.7, 20.0):
        s = 1j * w
        direct = loop.C_a @ np.linalg.solve(s * np.eye(3) - loop.A, -loop.B_a)
        assert loop.response(s) == pytest.approx(direct, rel=1e-10)
        assert loop.response(s) == pytest.approx(
            np.polyval(loop.num, s) / np.polyval(loop.den, s), rel=1e-12
        )


@pytest.mark.parametrize("loop", LOOPS)
def test_routh_agrees_with_the_eigenvalues_and_the_boundary_is_at_the_critical_gain(loop):
    for N in np.geomspace(1e-3, 1e3, 61):
        hurwitz = bool(np.all(np.linalg.eigvals(loop.closed(N)).real < 0))
        assert bool(loop.stable(N)) is hurwitz, N
    n_star = loop.critical_gain()
    if loop.G1 / loop.G2 <= loop.G3:
        assert math.isnan(n_star)  # no boundary: stable for every N > 0
        return
    # on the boundary (a2 a1 = a0) the cubic has the roots ±j√a1 = ±j√(N* G2) and −a2
    eig = np.linalg.eigvals(loop.closed(n_star))
    assert np.max(eig.real) == pytest.approx(0.0, abs=1e-9)
    assert np.max(eig.imag) == pytest.approx(math.sqrt(n_star * loop.G2), rel=1e-9)
    # (c N + G3) G2 > G1 is Routh's condition: stable above N*, unstable below
    assert loop.stable(n_star * (1 + 1e-6)) and not loop.stable(n_star * (1 - 1e-6))


def test_slip_loop_reads_the_laws_and_refuses_others():
    plant = PlantParams()
    pd = slip_loop(plant, PDController(G1=1.0, G2=2.0, u_max=5.0))
    assert (pd.c, pd.G1, pd.G2, pd.G3, pd.u_max) == (plant.c, 1.0, 2.0, 0.0, 5.0)
    sc = slip_loop(plant, SlipController(G1=1.0, G2=2.0, G3=3.0))
    assert (sc.G3, sc.u_max) == (3.0, math.inf)
    with pytest.raises(ValueError, match="PDController or law"):
        slip_loop(plant, TorqueController())
    with pytest.raises(ValueError, match="plant must be a PlantParams"):
        slip_loop("plant", PDController())
    with pytest.raises(ValueError, match=r"SlipLoop\.c must be > 0"):
        SlipLoop(c=0.0, G1=1.0, G2=1.0)
    with pytest.raises(ValueError, match=r"SlipLoop\.G2 must be finite"):
        SlipLoop(c=1.0, G1=1.0, G2=math.nan)
