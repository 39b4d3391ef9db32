"""Batched MuJoCo (qfrc_applied, NumPy control) against the single-cart passive-callback path."""

import numpy as np
import pytest

from mjtraction import Case, simulate
from mjtraction.engines.cart_batch import simulate_batch_mujoco

SPECS = [
    dict(friction="coulomb", controller="pd", x_r=2.0),
    dict(friction="coulomb", controller="pd", x_r=1.0, c=2.0, g_mu_max=1.5),  # expanded model
    dict(
        friction="soft-coulomb:sharpness=50",
        controller="slip",
        observer="soft-coulomb:scale=0.8,K2=1",
        x_r=20.0,
        u_max=10.0,
    ),
    dict(friction="lugre", controller="pd", x_r=1.5),
    dict(friction="friedland", controller="slip", x_r=10.0, u_max=10.0),
    dict(friction="hysteresis", controller="pd", x_r=1.5),
]
COLUMNS = ("x", "v", "v_s", "u", "f")


@pytest.fixture(scope="module")
def pair():
    cases = [Case.from_specs(duration=2.0, output_dt=0.002, **s) for s in SPECS]
    refs = [simulate(c, "mujoco", physics_dt=0.002) for c in cases]
    return cases, refs, simulate_batch_mujoco(cases, nthread=2, physics_dt=0.002)


def test_equals_passive_callback_path(pair):
    # Same model, same state, same force formula; qfrc_applied and qfrc_passive enter the
    # same smooth force. The only difference allowed is rounding: the callback path uses
    # math.tanh/exp on floats, the batch NumPy's (a few ulp), amplified by at most the
    # 1000 steps: 1e-11 absolute on O(1..20) signals is ~1e3 ulp.
    cases, refs, batch = pair
    for i, ref in enumerate(refs):
        for k in COLUMNS:
            np.testing.assert_allclose(
                getattr(batch, k)[i], getattr(ref, k), rtol=0, atol=1e-11, err_msg=f"{i} {k}"
            )
        if cases[i].observer is not None:
            np.testing.assert_allclose(batch.v_s_hat[i], ref.v_s_hat, rtol=0, atol=1e-11)
    assert np.all(np.isnan(batch.runaway_time))


def test_control_period_and_lane_independence(pair):
    cases, _, _ = pair
    case = cases[2]
    case = case.replace(control_dt=0.01)
    ref = simulate(case, "mujoco", physics_dt=0.002)
    b = simulate_batch_mujoco(
        [case, cases[0].replace(x_r=-3.0, control_dt=0.01)], nthread=1, physics_dt=0.002
    )
    np.testing.assert_allclose(b.x[0], ref.x, rtol=0, atol=1e-11)
    np.testing.assert_allclose(b.u[0], ref.u, rtol=0, atol=1e-11)


def test_runaway_lane_is_flagged_others_unaffected(pair):
    cases, _, _ = pair
    small = cases[0].replace(x_r=0.5)
    big = small.replace(x_r=8.0)
    b = simulate_batch_mujoco([small, big], bound=2.0, physics_dt=0.002)  # big: v_s > 2 m/s
    assert np.isnan(b.runaway_time[0]) and 0 < b.runaway_time[1] < 2.0
    assert np.all(np.isnan(b.x[1][b.t >= b.runaway_time[1]]))
    assert np.all(np.isfinite(b.x[1][b.t < b.runaway_time[1]]))
    ref = simulate(small, "mujoco", physics_dt=0.002).x
    np.testing.assert_allclose(b.x[0], ref, rtol=0, atol=1e-11)


def test_bad_arguments():
    a = Case.from_specs(duration=0.1, output_dt=0.002)
    with pytest.raises(ValueError, match="control_dt"):
        simulate_batch_mujoco([a.replace(control_dt=0.003)], physics_dt=0.002)
    with pytest.raises(ValueError, match="output_dt"):
        simulate_batch_mujoco([a], physics_dt=0.003)
    with pytest.raises(ValueError, match="duration, output_dt"):
        simulate_batch_mujoco([a, a.replace(dt=0.001)])
    with pytest.raises(ValueError, match="nthread"):
        simulate_batch_mujoco([a], nthread=-1)
