"""The four-wheel MuJoCo cart (mjtraction.vehicles) and its reduced model: axle loads at
rest and under acceleration, sticking from MuJoCo's dynamics, agreement with the reduced
model on laws (18) and (22), split-μ braking, the drive layouts, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mjtraction import Case, PlantParams, TorqueController
from mjtraction.specstrings import make_friction
from mjtraction.vehicles import (
    Cart4,
    Cart4Params,
    build_cart4,
    parse_vehicle,
    simulate_cart4,
    simulate_reduced4,
)

DT = 1e-3


def _torque_case(u: float, friction: str = "coulomb", g_mu_max: float = 8.0, duration=1.5):
    return Case(
        plant=PlantParams(g_mu_max=g_mu_max),
        friction=make_friction(friction, g_mu_max),
        controller=TorqueController(u=u),
        output_dt=DT,
        duration=duration,
    )


# --------------------------------------------------------------------------- axle loads
@pytest.mark.parametrize("contact", ["injected", "native"])
@pytest.mark.parametrize("cg_front", [0.2, 0.35])
def test_axle_loads_at_rest_are_the_static_split(contact, cg_front):
    # Statics of a rigid vehicle on two axles: N_f = m g l_r / L, N_r = m g l_f / L
    # (left and right alike by symmetry). Done-when: within 1 %; measured 3e-6.
    p = Cart4Params(cg_front=cg_front)
    cart = Cart4(_torque_case(0.0), p, contact=contact)
    n = cart.normal
    assert n[0] + n[1] == pytest.approx(p.static_front, rel=0.01)
    assert n[2] + n[3] == pytest.approx(p.static_rear, rel=0.01)
    assert n[0] == pytest.approx(n[1], rel=1e-9) and n[2] == pytest.approx(n[3], rel=1e-9)
    # the whole weight on the wheels (2e-6 measured: what is left of settling after 0.5 s)
    assert n.sum() == pytest.approx(p.mass * p.g, rel=1e-5)


@pytest.mark.parametrize("contact", ["native", "injected"])
def test_load_transfer_under_steady_acceleration_is_mah_over_L(contact):
    # Rear drive, constant torque, rolling on a high-μ road: after the pitch has settled
    # (0.7 s; the suspension's decay time is ~0.04 s) the rear axle gains and the front
    # loses ΔN = m a h / L, a measured from v(t). Tolerance 1.5 % of m a h / L, from what
    # the quasi-static formula leaves out: the wheels' spin angular momentum, Σ I_w a / r
    # in the pitch balance (Σ I_w / (m r h) = 0.27 % with these wheels), the pitch of the
    # sprung chassis moving the centre of mass back (≈ 0.4 %), the contacts' depth (< 0.2 %).
    # Measured: +0.74 % injected, +0.55 % native (its soft normal; the whole formula below).
    p = Cart4Params(wheel_inertia=1e-5)
    res = Cart4(_torque_case(3.0), p, drive="rear", contact=contact).run()
    tr, late = res.trajectory, slice(700, None)
    a = np.polyfit(tr.t[late], tr.v[late], 1)[0]
    assert a > 1.5  # it accelerates (u = 3 through c ≈ 1.5)
    transfer = p.mass * a * p.cg_height / p.wheelbase
    assert np.mean(res.n_rear[late]) - p.static_rear == pytest.approx(transfer, rel=0.015)
    assert p.static_front - np.mean(res.n_front[late]) == pytest.approx(transfer, rel=0.015)
    # and it is steady: the load does not oscillate any more
    assert np.std(res.n_rear[late]) < 1e-3 * transfer


def _full_transfer(p: Cart4Params, a: float) -> float:
    """The rear axle's load gain [N] at steady acceleration a [m/s²] (docs/vehicles.md,
    "The whole load transfer"): m a h / L, plus the four wheels' spin-up 4 I_w a / (r L),
    amplified by the sprung chassis' pitch θ = ΔN / (k L): its centre of mass moves back
    by (h + z_c − r) θ and up by (x_c + L/2 − l_f) θ."""
    L, h, r = p.wheelbase, p.cg_height, p.radius
    cx, cz = p.chassis_com()
    eps = p.chassis_mass * (p.g * (h + cz - r) + a * (cx + L / 2 - p.cg_front))
    eps /= p.stiffness * L**2
    return (p.mass * a * h / L + 4 * p.wheel_inertia * a / (r * L)) / (1.0 - eps)


# Measured (ΔN / full − 1): injected −1.8e-5 (defaults), +6.1e-5 (l_f 0.3, h 0.2); native
# −1.68e-3, +8.3e-4: the soft native normal (0.08 mm deep) moves it by that, not derived.
@pytest.mark.parametrize(("contact", "rtol"), [("injected", 2e-4), ("native", 3e-3)])
@pytest.mark.parametrize("geometry", [{}, {"cg_front": 0.3, "cg_height": 0.2}])
def test_the_whole_load_transfer_is_accounted_for(contact, rtol, geometry):
    # Default wheels (I_w = 2e-4: the spin-up is 5.3 % of m a h / L), rear drive rolling.
    p = Cart4Params(**geometry)
    res = Cart4(_torque_case(3.0), p, drive="rear", contact=contact).run()
    tr, late = res.trajectory, slice(700, None)
    a = np.polyfit(tr.t[late], tr.v[late], 1)[0]
    full = _full_transfer(p, a)
    assert full / (p.mass * a * p.cg_height / p.wheelbase) - 1 > 0.04  # beyond m a h / L
    assert np.mean(res.n_rear[late]) - p.static_rear == pytest.approx(full, rel=rtol)
    assert p.static_front - np.mean(res.n_front[late]) == pytest.approx(full, rel=rtol)


@pytest.mark.parametrize("drive", ["rear", "all"])
def test_injected_coulomb_sticks_with_the_force_from_mujocos_dynamics(drive):
    # Injected Coulomb friction far below its limit: every wheel must roll without slipping.
    # Rolling, energy balance of the whole vehicle: τ/r = (m + J_all / r²) a with J_all all
    # four wheels' spin inertia plus the driven wheels' armature (closed form, independent
    # of the code). The stick force comes from MuJoCo's mass matrix, not from u/c (which
    # knows nothing of the undriven wheels or the load transfer). Measured: 2e-9 relative,
    # slip <= 3.3e-5 m/s (the first steps, before the deadbeat stick correction acts).
    p = Cart4Params()
    res = Cart4(_torque_case(1.0, g_mu_max=5.0, duration=1.0), p, drive=drive).run()
    tr = res.trajectory
    n = 2 if drive == "rear" else 4
    tau = p.drive_inertia(drive) * 1.0 / p.radius
    a_rolling = (tau / p.radius) / (p.mass + (4 * p.wheel_inertia + n * p.armature) / p.radius**2)
    a = np.polyfit(tr.t[500:], tr.v[500:], 1)[0]
    assert a == pytest.approx(a_rolling, rel=1e-6)
    assert tr.f[-1] == pytest.approx(a_rolling, rel=1e-6)
    for w in ("fl", "fr", "rl", "rr"):
        assert np.max(np.abs(res.slip[w][10:])) < 1e-4, w
        assert np.max(np.abs(res.slip[w][500:])) < 1e-6, w


# --------------------------------------------------------------------------- reduced model
@pytest.mark.parametrize("drive", ["rear", "all"])
@pytest.mark.parametrize("law, x_r", [("pd", 1.0), ("slip", 5.0)])
def test_mujoco_cart4_and_the_reduced_model_agree_on_laws_18_and_22(law, x_r, drive):
    # Soft Coulomb (sharpness 20, stable at the undriven wheels' c ≈ 15: c·level·s·dt =
    # 0.6 < 2), g·μ = 2, |u| <= 10, 10 s at 1 ms. What the reduced model leaves out: the
    # suspension's pitch and heave (the initial drive step rings the pitch mode, so N
    # differs most in the first 0.1 s), the wheels' spin momentum in the pitch balance
    # (Σ I_w / (m r h) = 5.3 % of the transfer with the default wheels), the pitch rate in
    # the contact-point slip, one Euler step. Tolerances, about 2-3x the measured values:
    # Δx < 2e-3 x_r (measured <= 4.9e-4), Δv_s < 10 % of max |v_s| (measured 2-7 %),
    # after 1 s ΔN_r < 8 % of the run's largest transfer (5.3 % spin term + 3 % for the
    # rest; measured 0.7-3.5 %), and the same end point to 1e-3 x_r (measured <= 1.4e-4 m).
    case = Case.from_specs(
        friction="soft-coulomb:sharpness=20",
        controller=law,
        x_r=x_r,
        g_mu_max=2.0,
        u_max=10.0,
        output_dt=DT,
        duration=10.0,
    )
    mj = simulate_cart4(case, drive=drive)
    rd = simulate_reduced4(case, drive=drive)
    a, b = mj.trajectory, rd.trajectory
    assert np.max(np.abs(a.x - b.x)) < 2e-3 * x_r
    assert np.max(np.abs(a.v_s - b.v_s)) < 0.1 * np.max(np.abs(b.v_s))
    late = a.t >= 1.0
    transfer = np.max(np.abs(rd.n_rear - rd.n_rear[0]))
    assert transfer > 0.05  # there is load transfer to compare
    assert np.max(np.abs(mj.n_rear - rd.n_rear)[late]) < 0.08 * transfer
    assert a.x[-1] == pytest.approx(b.x[-1], abs=1e-3 * x_r)
    np.testing.assert_allclose(mj.n_front + mj.n_rear, Cart4Params().mass * 9.81, rtol=0.02)


def test_reduced_model_at_rest_and_rolling_closed_forms():
    # No drive: nothing moves, N is the static split exactly. The reduced model's own
    # equations are checked against a hand computation of step 4 of its derivation.
    p = Cart4Params()
    rd = simulate_reduced4(_torque_case(0.0, "soft-coulomb", 2.0, 1.0), p)
    assert np.all(rd.trajectory.x == 0.0)
    np.testing.assert_allclose(rd.n_front, p.static_front, rtol=1e-12)
    np.testing.assert_allclose(rd.n_rear, p.static_rear, rtol=1e-12)
    from mjtraction.vehicles.reduced import Reduced4

    model = Reduced4(_torque_case(1.0, "soft-coulomb", 2.0, 1.0), p)
    y = np.array([0.0, 0.3, -0.01, 0.02])
    a, n_f, n_r, F_f, F_r = model.forces(y)
    phi = [2.0 * math.tanh(100.0 * s) for s in (-0.01, 0.02)]  # soft Coulomb, eq. (5)
    assert p.mass * a == pytest.approx(F_f + F_r, rel=1e-12)  # m a = F_f + F_r
    assert n_r - p.static_rear == pytest.approx(p.mass * a * p.cg_height / p.wheelbase)
    assert F_f == pytest.approx(n_f * phi[0] / p.g) and F_r == pytest.approx(n_r * phi[1] / p.g)


# --------------------------------------------------------------------------- split-μ, drives
def test_split_mu_braking_with_rolling_high_mu_wheels_holds_the_heading():
    # Native contact, 5 m/s, the same dry-friction brake torque 0.1 N m on every wheel
    # (no motor rotors: armature 0). Left μ = 0.82, right 0.16: the low-μ (right) wheels
    # lock, the high-μ (left) ones keep rolling. The yaw moment (track/2)(F_left − F_right)
    # is there, but the two rolling left wheels stand in line along x: the car can only yaw
    # if one of them slides sideways, and the lateral force that prevents it (≤ 0.4 N) is far
    # inside their cones (≥ 2 N). Coulomb: no yaw. Measured 2.4e-6 rad after 1.5 s (the
    # stiction's creep at impratio 1e6). Before issue 24 (impratio 100 on the wheel geoms)
    # this run yawed 1.78e-3 rad and the test asserted that: the creep of a softer stiction,
    # not the physics (with the wheel-floor pairs it is 2.4e-6). Mirrored road: mirrored yaw.
    p = Cart4Params(armature=0.0)
    case = _torque_case(0.0, duration=1.5)
    runs = {}
    for name, split in (("left", (1.0, 0.2)), ("right", (0.2, 1.0)), ("uniform", None)):
        runs[name] = Cart4(case, p, contact="native", split=split, brake=0.1, v0=5.0).run()
    yaw = {k: r.yaw[-1] for k, r in runs.items()}
    assert 0.0 < yaw["left"] < 1e-5  # toward the high-μ side, held by the rolling wheels
    assert yaw["right"] == pytest.approx(-yaw["left"], rel=1e-6)
    assert abs(yaw["uniform"]) < 1e-9
    left = runs["left"]
    assert np.min(left.slip["fr"][300:]) < -1.0  # the low-μ wheels lock (slip = −v)
    assert np.all(np.abs(left.slip["fl"][300:]) < 0.05)  # the high-μ ones keep rolling
    assert runs["uniform"].trajectory.v[-1] < left.trajectory.v[-1]  # split-μ stops later


def _sliding_yaw(p: Cart4Params, mus, v0: float, t: float) -> float:
    """Yaw [rad] at t of a rigid planar car whose four wheels all slide (Coulomb, forces
    μ_i N_i against each contact point's velocity; N_i: the static axle loads plus the
    braking transfer m a h / L, half per wheel, a = the mean μ g): independent of MuJoCo."""
    from scipy.integrate import solve_ivp

    m, g, h, L = p.mass, p.g, p.cg_height, p.wheelbase
    y = p.track / 2
    xs, ys = (p.cg_front, p.cg_front, -p.cg_rear, -p.cg_rear), (y, -y, y, -y)
    a = (mus[0] + mus[1]) * g / 2  # each side carries m g / 2
    nf = (m * g * p.cg_rear / L + m * a * h / L) / 2
    nr = (m * g * p.cg_front / L - m * a * h / L) / 2
    ns = (nf, nf, nr, nr)
    iz = p.chassis_izz + p.chassis_mass * p.chassis_com()[0] ** 2
    iz += sum(
        p.wheel_mass * (x * x + yy * yy) + p.wheel_inertia for x, yy in zip(xs, ys, strict=True)
    )

    def f(_t, s):
        vx, vy, w, _ = s
        fx = fy = mz = 0.0
        for mu, n, x, yy in zip(mus, ns, xs, ys, strict=True):
            cx, cy = vx - w * yy, vy + w * x
            speed = math.hypot(cx, cy)
            ex, ey = -mu * n * cx / speed, -mu * n * cy / speed
            fx, fy, mz = fx + ex, fy + ey, mz + x * ey - yy * ex
        return [fx / m + w * vy, fy / m - w * vx, mz / iz, w]

    sol = solve_ivp(f, (0.0, t), [v0, 0.0, 0.0, 0.0], method="LSODA", rtol=1e-10, atol=1e-12)
    return float(sol.y[3, -1])


def test_split_mu_braking_with_locked_wheels_yaws_as_a_sliding_rigid_car():
    # Brake 1 N m on every wheel (> μ N r = 0.29 N m: all four lock within ~15 ms) on the
    # split-μ road: every wheel slides, nothing holds the heading, the car yaws toward the
    # high-μ side. Against the planar sliding-car ODE above at 0.1 s: measured −0.95 %.
    # Tolerance 3 %: the ODE starts locked (the wheels need ~15 ms to stop: +6 % at 0.05 s)
    # and ignores the frictionloss brake's creep (the wheels slowly spin up again: −5 % at
    # 0.2 s), the suspension's pitch and roll, the contacts' depth.
    p = Cart4Params(armature=0.0)
    mu = 8.0 / p.g
    res = Cart4(_torque_case(0.0, duration=0.1), p, contact="native", split=(1.0, 0.2),
                brake=1.0, v0=5.0).run()  # fmt: skip
    expected = _sliding_yaw(p, (mu, 0.2 * mu, mu, 0.2 * mu), 5.0, 0.1)
    assert expected > 0.05  # a real yaw, toward the high-μ (left) side
    assert res.yaw[-1] == pytest.approx(expected, rel=0.03)


def test_open_differential_splits_the_torque_equally_whatever_the_speeds():
    # Split-μ start with an open rear differential: the low-μ wheel spins up, the torques
    # on the two rear wheels stay equal (half the axle's each).
    case = _torque_case(1.0, g_mu_max=8.0, duration=0.5)
    cart = Cart4(case, Cart4Params(), contact="native", split=(1.0, 0.1))
    for _ in range(300):
        cart.step(cart.torque_per_u * 1.0)
    d, m = cart.data, cart.model
    import mujoco

    mujoco.mj_forward(m, d)
    dl, dr = (int(m.jnt_dofadr[m.joint(f"spin_{w}").id]) for w in ("rl", "rr"))
    assert d.qfrc_actuator[dl] == pytest.approx(d.qfrc_actuator[dr], rel=1e-12)
    assert d.qfrc_actuator[dl] == pytest.approx(0.5 * cart.torque_per_u * 1.0, rel=1e-12)
    r, v = cart.r, d.qvel[0]
    # the low-μ wheel (μ N r = 0.016 N m < its 0.1 N m) spins up: 0.078 m/s of slip after
    # 0.3 s; the high-μ one rolls (4e-4 m/s, the native contact's creep)
    assert r * d.qvel[dr] - v > 0.05
    assert abs(r * d.qvel[dl] - v) < 2e-3


def test_independent_torques_equal_the_open_differential_on_a_symmetric_road():
    # Law (18) does not use the slip, so one command per wheel or per axle is the same
    # torque on every wheel: the two layouts must give the same run (rounding aside).
    case = Case.from_specs(friction="soft-coulomb:sharpness=20", g_mu_max=2.0, output_dt=DT,
                           duration=2.0)  # fmt: skip
    a = simulate_cart4(case, drive="all", differential="open").trajectory
    b = simulate_cart4(case, drive="all", differential="independent").trajectory
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-12)


def test_external_loop_reproduces_run_bit_for_bit():
    case = Case.from_specs(friction="soft-coulomb:sharpness=20", g_mu_max=2.0, x_r=1.0,
                           output_dt=DT, duration=1.0)  # fmt: skip
    ref = simulate_cart4(case).trajectory
    cart = Cart4(case)
    obs = cart.reset()
    x = []
    for _ in range(len(ref.t)):
        x.append(obs["x"])
        u = 1.0 * (1.0 - obs["x"]) - 1.414 * obs["v"]  # eq. (18) by hand
        obs = cart.step(cart.torque_per_u * u)
    np.testing.assert_array_equal(np.array(x), ref.x)


def test_model_structure_and_drive_layouts():
    m = build_cart4(drive="all", differential="open", u_max=2.0)
    assert [m.actuator(i).name for i in range(m.nu)] == ["drive_front", "drive_rear"]
    p = Cart4Params()
    tau_axle = p.drive_inertia("all") * 2.0 / p.radius / 2
    np.testing.assert_allclose(m.actuator_ctrlrange, [[-tau_axle, tau_axle]] * 2)
    m = build_cart4(drive="front", differential="independent")
    assert [m.actuator(i).name for i in range(m.nu)] == ["motor_fl", "motor_fr"]
    assert not m.actuator_ctrllimited.any()
    assert m.joint("spin_fl").armature[0] == p.armature and m.joint("spin_rl").armature[0] == 0
    assert m.jnt_type[m.joint("root").id] == 0  # a free joint, not a slide
    assert m.body("chassis").subtreemass[0] == pytest.approx(p.mass)
    assert m.camera("track").id >= 0 and m.key("home").id >= 0


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "spec, match",
    [
        ("cart4:wheelbas=0.5", "unknown key.*wheelbas.*allowed: wheelbase"),
        ("cart4:wheelbase=-0.5", "wheelbase must be > 0"),
        ("cart4:wheelbase=0.5,cg_front=0.6", "cg_front"),
        ("cart4:cg_height=0.05", "cg_height must be above the wheel radius"),
        ("cart4:radius=nan", "radius must be finite"),
        ("cart4:stiffness=1", "too soft"),
        ("cart4:chassis_izz=1", "triangle"),
        ("cart4:wheelbase", "not key=value"),
        ("truck", "unknown vehicle 'truck'; allowed: cart, cart4"),
        ("cart:wheelbase=1", "takes no keys"),
    ],
)
def test_bad_vehicle_specs_name_the_problem(spec, match):
    with pytest.raises(ValueError, match=match):
        parse_vehicle(spec)


def test_vehicle_specs_parse():
    assert parse_vehicle("cart") is None
    assert parse_vehicle("cart4") == Cart4Params()
    p = parse_vehicle("cart4:wheelbase=0.6,cg_front=0.3")
    assert (p.wheelbase, p.cg_front, p.cg_rear) == (0.6, 0.3, pytest.approx(0.3))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"drive": "middle"}, "drive must be one of rear, front, all"),
        ({"differential": "locked"}, "differential must be one of open, independent"),
        ({"split": (1.0, -1.0)}, "split right scale must be > 0"),
        ({"split": 0.5}, "split must be"),
        ({"contact": "magic"}, "contact must be one of"),
        ({"integrator": "RK4"}, "integrator must be one of Euler, implicitfast"),
        ({"brake": -1.0}, "brake must be >= 0"),
        ({"physics_dt": 3e-3}, "output_dt .* whole multiple"),
        ({"v0": math.inf}, "v0 must be finite"),
    ],
)
def test_bad_cart4_options_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Cart4(_torque_case(0.0, "soft-coulomb", 2.0, 0.3), **kwargs)


def test_unstable_injected_step_and_stick_models_in_the_reduced_model_are_refused():
    sharp = Case.from_specs(friction="soft-coulomb", g_mu_max=5.0, output_dt=DT, duration=0.1)
    with pytest.raises(ValueError, match=r"stable step of soft-coulomb.*smaller physics_dt"):
        Cart4(sharp)
    with pytest.raises(ValueError, match="does not resolve sticking; coulomb"):
        simulate_reduced4(Case(output_dt=DT, duration=0.1))
    cart = Cart4(_torque_case(0.0, "soft-coulomb:sharpness=20", 2.0, 0.3))
    with pytest.raises(ValueError, match="one per actuator drive_rear"):
        cart.step([1.0, 2.0, 3.0])


# --------------------------------------------------------------------------- the CLI
def test_cli_vehicle_cart4_writes_the_axle_loads(tmp_path, capsys):
    from mjtraction.case import Trajectory
    from mjtraction.cli import main

    out = tmp_path / "c4.csv"
    argv = ["simulate", "--vehicle", "cart4", "--controller", "torque:u=0", "--step", "0"]
    argv += ["--friction", "soft-coulomb", "--duration", "0.5", "--out", str(out)]
    assert main(argv) == 0
    cols = Trajectory.load_columns(out)
    p = Cart4Params()
    # at rest: the static split N_f = m g l_r / L, N_r = m g l_f / L (closed form)
    assert cols["n_front"][-1] == pytest.approx(p.mass * p.g * p.cg_rear / p.wheelbase, rel=1e-9)
    assert cols["n_rear"][-1] == pytest.approx(p.mass * p.g * p.cg_front / p.wheelbase, rel=1e-9)
    assert "ran cart4 (rear drive)" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, msg",
    [
        (["--vehicle", "cart4:wheelbase=-1"], "wheelbase"),
        (["--vehicle", "bus"], "unknown vehicle 'bus'"),
        (["--drive", "all"], "--drive applies only to --vehicle cart4"),
        (["--road", "split:left=1,right=0.2"], "add --vehicle cart4"),
        (["--vehicle", "cart4", "--grade", "5"], "--grade is not supported on --vehicle cart4"),
    ],
)
def test_cli_vehicle_bad_input_exits_2(argv, msg, tmp_path, capsys):
    from mjtraction.cli import main

    out = tmp_path / "x.csv"
    assert main(["simulate", *argv, "--out", str(out)]) == 2
    assert msg in capsys.readouterr().err
    assert not out.exists()
