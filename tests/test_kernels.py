"""One definition, two forms: each friction kernel as plain Python on floats (one cart
stepped from Python) and compiled by numba over arrays (lanes) give the same numbers."""

from __future__ import annotations

import numpy as np
import pytest

from mjtraction.friction import FRICTION_MODELS, Coulomb, stick_correction

rng = np.random.default_rng(7)
VS = np.concatenate([rng.normal(0, 1e-4, 150), rng.normal(0, 0.5, 150), [0.0, 1e-3, -1e-3]])
Z = np.concatenate([rng.normal(0, 1e-5, 150), rng.normal(0, 1e-2, 153)])
V = rng.normal(0, 2, len(VS))
HOLD = rng.normal(0, 1.5, len(VS))


@pytest.mark.parametrize("name", list(FRICTION_MODELS))
def test_scalar_and_lane_forms_are_identical(name):
    model = FRICTION_MODELS[name](level=1.3)
    z = Z[:, None] if model.n_states else None
    lanes = model.force(VS, z, v=V, hold=HOLD)
    force = model.scalar_force()
    scalar = [force(VS[i], Z[i] if model.n_states else 0.0, V[i], HOLD[i]) for i in range(len(VS))]
    # The same IEEE operations in the same order: numba's compiled ufunc and CPython's math
    # give bit-identical results here (measured max |diff| = 0).
    np.testing.assert_array_equal(np.array(scalar), lanes)
    if model.n_states:
        advance = model.scalar_advance()
        lanes_z = model.advance(VS, z, 1e-3)[:, 0]
        scalar_z = [advance(VS[i], Z[i], 1e-3) for i in range(len(VS))]
        np.testing.assert_array_equal(np.array(scalar_z), lanes_z)


@pytest.mark.parametrize("name", list(FRICTION_MODELS))
def test_lane_models_broadcast_parameters(name):
    # A lane model's fields are (N,) arrays: each lane equals the model with that lane's
    # parameter, computed alone.
    cls = FRICTION_MODELS[name]
    levels = np.array([0.5, 1.0, 2.0])
    stacked = object.__new__(cls)
    for f, val in vars(cls(level=1.0)).items():
        object.__setattr__(stacked, f, val)
    object.__setattr__(stacked, "level", levels)
    n = len(levels)
    z = Z[:n, None] if cls.n_states else None
    got = stacked.force(VS[:n], z, v=V[:n], hold=HOLD[:n])
    for i, lvl in enumerate(levels):
        one = cls(level=lvl).force(VS[i], None if z is None else z[i], v=V[i], hold=HOLD[i])
        assert got[i] == one


def test_stick_correction_is_the_deadbeat_limit():
    # k_eff = min(k, 1/(c dt)): for k = 1e4, c = 2, dt = 1e-3, k_eff = 500 (Δk = −9500);
    # no correction in continuous time or for a model without a stick term.
    assert stick_correction(Coulomb(), 2.0, 1e-3) == pytest.approx(500.0 - 1e4)
    assert stick_correction(Coulomb(), 2.0, None) == 0.0
    assert stick_correction(FRICTION_MODELS["soft-coulomb"](), 2.0, 1e-3) == 0.0
    lanes = stick_correction(Coulomb(), np.array([1.0, 2.0]), 1e-3)
    np.testing.assert_allclose(lanes, [1000.0 - 1e4, 500.0 - 1e4])
