"""mjtraction.control.conic (Clarabel directly): its PSD vectorisation, an SDP with a closed-form
answer, and the MPC's QP against the KKT system solved in NumPy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mjtraction.control.conic import Cone, affine_rows, solve, svec


def test_svec_is_an_isometry_of_the_trace_inner_product():
    rng = np.random.default_rng(1)
    X, Y = (a + a.T for a in rng.normal(size=(2, 4, 4)))
    assert svec(X) @ svec(Y) == pytest.approx(np.trace(X @ Y), rel=1e-14)
    assert svec(np.array([[1.0, 2.0], [2.0, 3.0]])) == pytest.approx([1, 2 * math.sqrt(2), 3])


def test_an_sdp_with_a_closed_form_answer():
    """min t s.t. t I − S ≽ 0 is λmax(S): 3 + √2 for this tridiagonal S (3 + √2 cos(kπ/4))."""
    S = np.array([[3.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 3.0]])
    A, b = affine_rows(lambda x: svec(x[0] * np.eye(3) - S), 1)
    res = solve(None, np.array([1.0]), [(Cone("psd", 3), A, b)], "no clarabel")
    assert res.solved
    assert res.x[0] == pytest.approx(3 + math.sqrt(2), abs=1e-7)  # the solver's tolerance


def test_mpc_qp_matches_the_kkt_solution_when_the_bounds_are_inactive():
    from mjtraction.control.mpc import _solve_qp

    n, r = 8, 1e-2
    v = dict(s_init=0.1, target=0.3, alpha=0.9, beta=0.05, gamma=0.002, u_prev=2.0, request=1e3)
    u0, status = _solve_qp(n, r, v)
    assert status == "Solved"
    # The same problem by hand: x = (u, s), equality rows E x = e, cost ½xᵀPx + qᵀx.
    E = np.zeros((n, 2 * n))
    E[:, :n] = -v["beta"] * np.eye(n)
    E[:, n:] = np.eye(n) - v["alpha"] * np.eye(n, k=-1)
    e = np.full(n, v["gamma"])
    e[0] += v["alpha"] * v["s_init"]
    # Σ (s_k − s*)² + r [(u_0 − u_prev)² + Σ (u_k − u_{k−1})²], written term by term
    P = np.zeros((2 * n, 2 * n))
    P[n:, n:] = 2 * np.eye(n)
    for k in range(n):
        P[k, k] += 2 * r
        if k:
            P[k - 1, k - 1] += 2 * r
            P[k, k - 1] -= 2 * r
            P[k - 1, k] -= 2 * r
    q = np.concatenate([np.zeros(n), np.full(n, -2 * v["target"])])
    q[0] = -2 * r * v["u_prev"]
    K = np.block([[P, E.T], [E, np.zeros((n, n))]])
    x = np.linalg.solve(K, np.concatenate([-q, e]))
    assert 0 < x[0] < v["request"]  # the bounds are inactive, so the KKT solution is it
    assert u0 == pytest.approx(x[0], rel=1e-6)  # interior-point tolerance
