"""The step-level MuJoCo cart: reset/step/observations, an external loop, state, the MJCF."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from own_models import PIDPosition

from mjtraction import Case, PlantParams, TorqueController, simulate
from mjtraction.engines.cart import Cart
from mjtraction.engines.cartmodel import SENSORS

DT = 1e-3


def test_observations_are_the_mjcf_sensors():
    # The named observations equal MuJoCo's own sensor readings at the same state
    # (mj_forward computes the sensors): exactly, they are the same numbers.
    case = Case.from_specs(friction="soft-coulomb", x_r=2.0, output_dt=DT, duration=1.0)
    cart = Cart(case)
    obs = cart.reset()
    for _ in range(300):
        obs = cart.step(0.05)
    d = cart.data
    mujoco.mj_forward(cart.model, d)
    for name in SENSORS:
        assert obs[name] == d.sensor(name).data[0], name
    assert obs["drive_torque"] == pytest.approx(0.05, abs=0)  # within ctrlrange: applied


def test_external_loop_with_a_hand_written_law_is_bit_identical():
    # A user's own loop: law (18) written by hand on the named observations, stepping the
    # cart with the drive torque. It must reproduce the package's closed loop exactly.
    case = Case.from_specs(friction="lugre", controller="pd", x_r=2.0, output_dt=DT, duration=3.0)
    ref = simulate(case, "mujoco")
    cart = Cart(case)
    obs = cart.reset()
    x = []
    for _ in range(len(ref.t)):
        x.append(obs["cart_pos"])
        u = 1.0 * (2.0 - obs["cart_pos"]) - 1.414 * obs["cart_vel"]  # eq. (18)
        obs = cart.step(cart.torque_per_u * u)
    np.testing.assert_array_equal(np.array(x), ref.x)


def test_torque_limit_is_the_motors_ctrlrange():
    case = Case.from_specs(u_max=2.0, output_dt=DT, duration=0.1)
    cart = Cart(case)
    tau = cart.physical.torque_from_u(2.0)
    np.testing.assert_allclose(cart.model.actuator_ctrlrange[cart._act], [-tau, tau])
    assert cart.model.actuator_ctrllimited[cart._act]
    cart.reset()
    obs = cart.step(10 * tau)  # asked for more: MuJoCo clamps to ctrlrange
    assert obs["drive_torque"] == pytest.approx(tau, rel=1e-12)
    unlimited = Cart(Case.from_specs(output_dt=DT, duration=0.1))
    assert not unlimited.model.actuator_ctrllimited[unlimited._act]


def test_rest_pose_is_the_home_keyframe():
    cart = Cart(Case.from_specs(output_dt=DT, duration=0.1), contact="native")
    key = cart.model.key("home")
    cart.reset()
    np.testing.assert_array_equal(cart.data.qpos, key.qpos)
    # Settled: the wheels carry the weight, so nothing moves without a drive (the contact
    # is stiff: a vertical drift below 1e-9 m over 0.2 s).
    z0 = cart.data.qpos.copy()
    for _ in range(200):
        cart.step(0.0)
    assert np.max(np.abs(cart.data.qpos - z0)) < 1e-9


def test_save_and_restore_with_a_stateful_law_is_bit_identical():
    case = Case(
        friction=Case.from_specs(friction="lugre").friction,
        controller=PIDPosition(Kd=1.414, Ki=0.2),  # a law with a state: its integral
        observer=Case.from_specs(observer="soft-coulomb:scale=0.8").observer,
        x_r=2.0,
        duration=2.0,
        output_dt=DT,
        control_dt=5 * DT,
    )
    cart = Cart(case)
    for _ in range(1003):  # mid sample period: the phase is part of the state
        cart.closed_loop_step()
    snap = cart.get_state()
    assert snap[1].q[0] != 0.0  # the law's integral is in the snapshot

    def more():
        out = []
        for _ in range(700):
            cart.closed_loop_step()
            out.append((*cart.data.qpos, *cart.data.qvel, cart.get_state()[1].u))
        return np.array(out)

    first = more()
    cart.set_state(snap)
    np.testing.assert_array_equal(more(), first)
    cart.reset()
    assert cart.get_state()[1].q[0] == 0.0


def test_torque_controller_rolls_at_eq_13():
    # Open loop u = 0.5 below the friction limit c·g·μmax: rolling without slipping at
    # v̇ = u/c (eq. 13) on both engines; the analytic engine exactly, MuJoCo with c = 2
    # (finite J) to rounding plus Coulomb's deadbeat stick (1e-12 of the speed).
    case = Case(
        plant=PlantParams(c=2.0),
        controller=TorqueController(u=0.5),
        duration=2.0,
        output_dt=DT,
    )
    for engine in ("analytic", "mujoco"):
        traj = simulate(case, engine)
        np.testing.assert_allclose(traj.v, 0.25 * traj.t, rtol=0, atol=1e-9, err_msg=engine)
        assert np.all(traj.u == 0.5)


def test_torque_controller_time_table():
    law = TorqueController(times=(0.0, 1.0, 2.0), values=(0.0, 1.0, 1.0))
    assert law.update(0.5, 0.0, 0.0, 0.0, 0.0, None, None)[0] == pytest.approx(0.5)
    u, _ = law.update(np.array([0.25, 3.0]), 0.0, np.zeros(2), np.zeros(2), 0.0, None, None)
    np.testing.assert_allclose(u, [0.25, 1.0])
    with pytest.raises(ValueError, match="increasing"):
        TorqueController(times=(1.0, 0.5), values=(0.0, 1.0))


def test_step_refuses_bad_torque():
    cart = Cart(Case.from_specs(output_dt=DT, duration=0.1))
    with pytest.raises(ValueError, match="torque"):
        cart.step(math.nan)


def test_slip_colouring_blends_from_the_tyres_own_colour():
    """The tyres are dark through their material; blending slip colour from geom_rgba (the
    default grey, which overrides the material once changed) turned them light grey at
    the slightest slip, in the videos and the viewer alike."""
    from mjtraction.engines.cartmodel import rest_rgba

    m = Cart(Case.from_specs(duration=0.1)).model
    tyres = [m.geom(n).id for n in ("tyre_left", "tyre_right")]
    rest = rest_rgba(m, tyres)
    for g, rgba in zip(tyres, rest, strict=True):
        assert m.geom_matid[g] >= 0
        assert np.array_equal(rgba, m.mat_rgba[m.geom_matid[g]])
        assert not np.array_equal(rgba, m.geom_rgba[g])  # the trap: not the geom's grey


def test_slip_rgba_is_continuous_from_the_rest_colour_to_red():
    # The one colour function of the video scene and the viewer: at v_s = 0 the dark tyre
    # exactly (not the light geom grey), a slight slip a slight change (at most the share
    # |v_s|/slip_full of the distance to red per channel), fully red from slip_full on.
    from mjtraction.engines.cartmodel import SLIP_RED, rest_rgba, slip_rgba

    m = Cart(Case.from_specs(duration=0.1)).model
    tyres = [m.geom(n).id for n in ("tyre_left", "tyre_right")]
    rest = rest_rgba(m, tyres)
    dark = m.mat_rgba[m.geom_matid[tyres[0]]]
    assert np.array_equal(slip_rgba(rest, 0.0, 0.5), rest)
    assert np.max(dark[:3]) < 0.3  # the tyre is dark: what the old bug turned light grey
    for v_s in (1e-3, -1e-3, 0.01):
        step = np.abs(slip_rgba(rest, v_s, 0.5) - rest)
        assert np.all(step <= abs(v_s) / 0.5 * np.abs(SLIP_RED - rest) + 1e-15)  # 1e-15: rounding
    np.testing.assert_allclose(slip_rgba(rest, 0.25, 0.5)[0], 0.5 * (dark + SLIP_RED), 1e-15)
    for v_s in (0.5, -0.5, 7.0):
        np.testing.assert_array_equal(slip_rgba(rest, v_s, 0.5), [SLIP_RED, SLIP_RED])
