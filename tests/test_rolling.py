"""The batched MuJoCo engine's rolling tail (mjtraction.engines.rolling) against mj_step.

The tail replaces ``mj_step`` by MuJoCo's own Euler recurrence in a lane's last stick
phase. The recurrence differs from MuJoCo only by MuJoCo's rounding of a zero bias force
(measured: a few 1e-17 N m on the axle at some wheel angles, 1e-19 rad/s in ω per step), and
the rolling loop is stable, so whole runs must agree to rounding: the tolerance below is
1e-12 of each signal's scale (the measured difference on these grids is 0).
"""

import mujoco
import numpy as np
import pytest

from mjtraction import Case
from mjtraction.engines.cart import Cart
from mjtraction.engines.cart_batch import simulate_batch_mujoco
from mjtraction.engines.recording import METRICS, StreamSpec
from mjtraction.engines.rolling import eligible

RTOL = 1e-12  # of each signal's scale: rounding only (module doc)


def grid(duration=30.0, **kw):
    """Law (18) steps across its critical step (3.28 m): converged lanes with one or
    several stick phases, lanes that stick and slip again, and diverging lanes."""
    base = Case.from_specs(friction="coulomb", controller="pd", duration=duration, **kw)
    return [base.replace(x_r=x) for x in (0.5, 1.0, 2.0, 2.9, 3.2, 3.4, 5.0, -2.5)]


def run(cases, roll, **kw):
    return simulate_batch_mujoco(
        cases, metrics=StreamSpec(), trajectories=True, rolling_tail=roll, nthread=2, **kw
    )


def assert_close(fast, ref):
    def peak(sig):
        return np.nanmax(np.abs(sig), axis=1, keepdims=True)

    # each lane's scale of position, speed (a slip that stays ~1e-17 is measured against the
    # cart's speed) and acceleration
    scales = {"x": peak(ref.x), "v": peak(ref.v), "u": peak(ref.u)}
    scales["v_s"], scales["f"] = np.maximum(peak(ref.v_s), scales["v"]), scales["u"]
    for k, scale in scales.items():
        a, b = getattr(fast, k), getattr(ref, k)
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=k)
        assert np.nanmax(np.abs(a - b) / scale) <= RTOL, k
    np.testing.assert_array_equal(fast.runaway_time, ref.runaway_time)
    np.testing.assert_array_equal(fast.metrics["outcome"], ref.metrics["outcome"])
    np.testing.assert_array_equal(fast.metrics["settling_time"], ref.metrics["settling_time"])
    for k in METRICS[2:]:
        a, b = fast.metrics[k], ref.metrics[k]
        np.testing.assert_allclose(a, b, rtol=RTOL, atol=RTOL * 10.0, err_msg=k)


def test_tail_equals_full_mujoco_runs():
    cases = grid()
    fast, ref = run(cases, True), run(cases, False)
    assert_close(fast, ref)
    out = ref.metrics["outcome"]
    rolled = np.isfinite(fast.rolling_from)
    assert rolled[out == "converged"].all() and not rolled[out == "diverged"].any()
    assert {"converged", "diverged"} <= set(out)  # both kinds side by side
    assert np.isnan(ref.rolling_from).all()
    # a rolled lane really stuck from then on (the reference's own samples say so)
    t = ref.t
    for i in np.flatnonzero(rolled):
        after = t >= fast.rolling_from[i]
        assert np.all(np.abs(ref.v_s[i][after]) < cases[i].friction.eps), i
    # the failure side: lanes whose wheel stuck at a whole second and slipped again later
    # (an attempt that must be undone); the reference run says which they are
    eps = cases[0].friction.eps
    whole = np.arange(0, len(t), round(1.0 / cases[0].output_dt))
    retried = 0
    for i in range(len(cases)):
        stuck = whole[np.abs(ref.v_s[i][whole]) < eps]
        slips = np.flatnonzero(np.abs(ref.v_s[i]) >= eps)
        retried += bool(len(stuck) and len(slips) and stuck.min() < slips.max())
    assert retried >= 2


def test_tail_with_sampled_law_slip_law_and_observer():
    cases = grid(duration=20.0, control_dt=0.01)
    assert_close(run(cases, True), run(cases, False))
    obs = [
        Case.from_specs(
            friction="coulomb", controller="slip", observer="coulomb:K2=1", x_r=x, duration=20.0
        )
        for x in (1.0, 4.0)
    ]
    fast, ref = run(obs, True), run(obs, False)
    assert_close(fast, ref)
    for k in ("v_s_hat",):
        np.testing.assert_allclose(getattr(fast, k), getattr(ref, k), rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "what",
    [
        dict(integrator="implicitfast"),
        dict(wheel_contacts=True),
        dict(friction="soft-coulomb"),
        dict(friction="hysteresis"),
    ],
)
def test_tail_only_where_the_recurrence_is_mujocos(what):
    friction = what.pop("friction", "coulomb")
    cases = [Case.from_specs(friction=friction, controller="pd", x_r=1.0, duration=8.0)]
    res = simulate_batch_mujoco(cases, rolling_tail=True, nthread=1, **what)
    assert np.isnan(res.rolling_from).all()


def test_rolling_tail_must_be_a_bool():
    with pytest.raises(ValueError, match="rolling_tail"):
        simulate_batch_mujoco(grid(duration=1.0), rolling_tail="yes")


def test_recurrence_is_mujocos_euler_step():
    """The recurrence of the module doc, stepped beside mj_step under random forces."""
    cart = Cart(Case.from_specs(friction="coulomb", controller="pd"))
    inv = eligible(cart, cart.loop)
    assert inv is not None
    m = cart.model
    d = mujoco.MjData(m)
    d.qpos[:] = cart.home
    mujoco.mj_forward(m, d)
    ix, iv, iw, r, dt = cart._ix, cart._iv, cart._iw, cart.r, m.opt.timestep
    x, v, w = d.qpos[ix], d.qvel[iv], d.qvel[iw]
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(5000):
        f, tau = rng.normal() * 3.0, rng.normal() * 5.0
        d.qfrc_applied[iv], d.qfrc_applied[iw], d.ctrl[cart._act] = f, -r * f, tau
        mujoco.mj_step(m, d)
        v = v + f * inv[0] * dt
        w = w + (-r * f + tau) * inv[1] * dt
        x = x + v * dt
        assert v == d.qvel[iv] and x == d.qpos[ix]
        worst = max(worst, abs(w - d.qvel[iw]) / max(abs(w), 1.0))
        w = d.qvel[iw]  # the bias rounding does not accumulate in this comparison
    assert worst < 1e-15
