"""MuJoCo engine against the analytic engine and against closed forms.

References are independent of the MuJoCo engine: the analytic engine (SciPy LSODA on eqs.
15-17), eq. (13) for rolling, μ·g for sliding.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from mjtraction import Case, PhysicalParams, SimulationError, simulate
from mjtraction.analysis.describing import outcome
from mjtraction.engines import callback
from mjtraction.engines.cart import Cart, simulate_mujoco
from mjtraction.engines.cartmodel import C_ONE, build_model, physical_params

DT = 1e-3

FRICTIONS = {
    "soft-coulomb": "soft-coulomb:sharpness=50",
    "friedland": "friedland",  # eqs. (8)-(9)
    "lugre": "lugre",
}
SETUPS = {
    "pd-step-1": dict(controller="pd", x_r=1.0, duration=12.0),  # eq. (18), Figure 5
    "slip-step-50": dict(controller="slip", u_max=10.0, x_r=50.0, duration=12.0),  # eq. (22)
    "observer-0.8": dict(  # Figure 8: observer level underestimated by 20%
        controller="slip",
        u_max=10.0,
        x_r=50.0,
        duration=12.0,
        observer="soft-coulomb:sharpness=50,scale=0.8",
    ),
}


# --------------------------------------------------------------------------- model
def test_scene_has_named_elements_and_wheels_carry_the_weight():
    case = Case.from_specs(output_dt=DT, duration=1.0)
    sim = Cart(case, contact="native")
    m, d = sim.model, sim.data
    for kind, name in [
        (mujoco.mjtObj.mjOBJ_BODY, "cart"),
        (mujoco.mjtObj.mjOBJ_BODY, "drive_axle"),
        (mujoco.mjtObj.mjOBJ_JOINT, "slide"),
        (mujoco.mjtObj.mjOBJ_JOINT, "axle"),
        (mujoco.mjtObj.mjOBJ_ACTUATOR, "drive"),
        (mujoco.mjtObj.mjOBJ_SENSOR, "cart_pos"),
        (mujoco.mjtObj.mjOBJ_SENSOR, "cart_vel"),
        (mujoco.mjtObj.mjOBJ_SENSOR, "axle_vel"),
        (mujoco.mjtObj.mjOBJ_CAMERA, "track"),
        (mujoco.mjtObj.mjOBJ_GEOM, "floor"),
    ]:
        assert mujoco.mj_name2id(m, kind, name) >= 0, name
    # At rest the only contacts are the two drive-wheel spheres, and together they carry
    # m g: the settled state has no vertical acceleration, so this holds to solver
    # tolerance (1e-10 relative asked of Newton; 1e-6 leaves room for the soft settling).
    wheels = {m.geom("wheel_left").id, m.geom("wheel_right").id}
    normal = 0.0
    for j in range(d.ncon):
        assert {d.contact[j].geom1, d.contact[j].geom2} & wheels
        force = np.zeros(6)
        mujoco.mj_contactForce(m, d, j, force)
        normal += force[0]
    assert d.ncon == 2
    assert normal == pytest.approx(sim.mass * sim.physical.g, rel=1e-6)
    idler = m.geom("idler")
    assert idler.contype[0] == 0 and idler.conaffinity[0] == 0  # no traction from the idler


def test_mjspec_sets_physical_parameters_exactly():
    p = PhysicalParams(m=2.5, J=0.04, r=0.15, g=9.0, mu_max=0.3)
    model = build_model(p, "native", dt=5e-4)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    slide, axle = model.joint("slide").dofadr[0], model.joint("axle").dofadr[0]
    # The mass matrix is what MuJoCo integrates with: m on the slide, J on the axle.
    assert M[slide, slide] == pytest.approx(p.m, rel=1e-12)
    assert M[axle, axle] == pytest.approx(p.J, rel=1e-12)
    assert M[slide, axle] == 0.0
    assert model.geom("wheel_left").size[0] == pytest.approx(p.r)
    assert model.geom("wheel_left").friction[0] == pytest.approx(p.mu_max)
    assert model.opt.gravity[2] == pytest.approx(-p.g)
    assert model.opt.timestep == 5e-4
    injected = build_model(p, "injected")
    assert injected.geom("wheel_left").condim[0] == 1  # normal force only


def test_c_one_is_approximated_by_a_large_inertia():
    p = physical_params(Case.from_specs(c=1.0, g_mu_max=2.0))
    assert p.c == pytest.approx(C_ONE, rel=1e-12)
    assert p.J == pytest.approx(1000 * p.m * p.r**2, rel=1e-9)
    assert p.g_mu_max == pytest.approx(2.0, rel=1e-12)
    p3 = physical_params(Case.from_specs(c=3.0))
    assert p3.J == pytest.approx(p3.m * p3.r**2 / 2.0, rel=1e-12)


@pytest.mark.parametrize(
    "kwargs",
    [dict(m=-1.0), dict(r=0.0), dict(mu_max=-0.1), dict(m=math.nan), dict(J=math.inf)],
)
def test_bad_physical_parameters_refused(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        PhysicalParams(**{**dict(m=1.0, J=1.0, r=0.1, g=9.81, mu_max=0.1), **kwargs})


@pytest.mark.parametrize(
    ("physical", "match"),
    [
        (PhysicalParams(m=1.0, J=1.0, r=1e-5, mu_max=0.1 / 0.981), "r = "),
        (PhysicalParams(m=1.0, J=10.0, r=0.1, mu_max=0.5), "g·mu_max"),
        (PhysicalParams(m=1.0, J=0.01, r=0.1, mu_max=1 / 9.81), "c = 1"),
    ],
)
def test_physical_parameters_checked_before_mujoco(physical, match):
    with pytest.raises(ValueError, match=match):
        simulate_mujoco(Case.from_specs(c=1.0, output_dt=DT, duration=0.01), physical=physical)


def test_bad_engine_options_refused():
    case = Case.from_specs(output_dt=DT, duration=0.01)
    with pytest.raises(ValueError, match="contact"):
        simulate_mujoco(case, contact="glue")
    with pytest.raises(ValueError, match="integrator"):
        simulate_mujoco(case, integrator="leapfrog")
    with pytest.raises(ValueError, match="multiple"):
        simulate_mujoco(case.replace(control_dt=1.5e-3))


# --------------------------------------------------------------------------- injected
def _assert_engines_agree(case: Case, ref, got) -> None:
    """MuJoCo (got) against the analytic engine (ref) for the same case."""
    # Tolerances: two first-order effects, each bounded a priori. (1) c = 1 runs as
    # c = 1 + 1e-3 (C_ONE): the rolling acceleration u/c is 0.1% lower, so at most
    # (C_ONE - 1)·|x_r| in position (nothing when c > 1). (2) MuJoCo's semi-implicit Euler
    # is first order: its sampled signals lag or lead by about one step, dt·max|ẋ| in x
    # and dt·max|v̇_s| in v_s. Both stay well under the 1% aim (at most 0.15% of the step
    # here); measured errors are 1% to 85% of these bounds (docs/mujoco.md).
    c_off = (C_ONE - 1.0) if case.plant.c == 1.0 else 0.0
    tol_x = c_off * abs(case.x_r) + DT * np.max(np.abs(ref.v))
    tol_vs = np.max(np.abs(np.diff(ref.v_s)))  # = dt·max|v̇_s|
    assert tol_x < 0.01 * abs(case.x_r)
    assert np.max(np.abs(got.x - ref.x)) < tol_x
    assert np.max(np.abs(got.v_s - ref.v_s)) < tol_vs
    if case.observer is not None:
        assert np.max(np.abs(got.v_s_hat - ref.v_s_hat)) < tol_vs
    # v = ∫f: the same two effects, (C_ONE − 1)·max|v| and one step of v̇.
    tol_v = c_off * np.max(np.abs(ref.v)) + np.max(np.abs(np.diff(ref.v)))
    assert np.max(np.abs(got.v - ref.v)) < tol_v
    # Traction per unit mass f jumps by up to 2·level within a step where the slip reverses,
    # so a one-step timing offset makes single samples differ by that jump; on average over
    # the run the two engines' f agree within 1% of the level (measured <= 0.14%).
    assert np.mean(np.abs(got.f - ref.f)) < 0.01 * case.plant.g_mu_max


def _physics_dt(friction: str) -> float:
    """The physics step at which the one-step-lag bound of _assert_engines_agree holds:
    half of DT for LuGre, whose presliding oscillator is fast against 1 ms (see below)."""
    return DT / 2 if friction.startswith("lugre") else DT


@pytest.mark.parametrize("setup", list(SETUPS))
@pytest.mark.parametrize("friction", list(FRICTIONS))
def test_injected_friction_matches_analytic(friction, setup):
    case = Case.from_specs(friction=FRICTIONS[friction], output_dt=DT, **SETUPS[setup])
    # The one-step-lag bound assumes every mode is slow against the physics step. LuGre's
    # presliding is an oscillator at ω_n = √(c·level·σ0) = 316 rad/s (ω_n·dt = 0.32 at 1 ms),
    # lightly damped once its bristle damping fades with slip (v_damping = 1 mm/s): Euler's
    # phase error on it is O(ω_n·dt) relative, beyond one step (measured 1.26 × the bound at
    # step 1). At 0.5 ms (ω_n·dt = 0.16) the premise holds again; the first-order convergence
    # itself is tested in test_injected_lugre_converges_at_first_order.
    got = simulate(case, "mujoco", contact="injected", physics_dt=_physics_dt(friction))
    assert got.engine == "mujoco-injected"
    _assert_engines_agree(case, simulate(case), got)


def test_injected_lugre_converges_at_first_order():
    # Halving the physics step halves (or better) the slip error to the analytic engine:
    # MuJoCo converges to the reference, the error is the step's (measured ratios 0.46, 0.37).
    case = Case.from_specs(friction="lugre", controller="pd", x_r=1.0, duration=2.0, output_dt=DT)
    ref = simulate(case)
    err = [
        np.max(np.abs(simulate(case, "mujoco", physics_dt=dt).v_s - ref.v_s))
        for dt in (DT, DT / 2, DT / 4)
    ]
    assert err[1] < 0.55 * err[0] and err[2] < 0.55 * err[1]


@pytest.mark.parametrize(
    ("friction", "c"),
    [
        ("coulomb:stiction=1.3", 1.0),  # stick-slip through the discrete hold
        ("hysteresis", 1.0),  # needs hold: branch choice
        ("adhesion", 1.0),  # needs the cart velocity
        ("reset-integrator", 1.0),  # dynamic, through the core's generic methods
        ("soft-coulomb", 2.0),  # c > 1: a finite J, no c offset
        ("lugre", 3.0),
    ],
)
def test_injected_other_models_and_inertia_ratios(friction, c):
    case = Case.from_specs(
        friction=friction, c=c, controller="slip", u_max=10.0, x_r=5.0, output_dt=DT, duration=6.0
    )
    # LuGre at c = 3: ω_n·dt = √(3·σ0)·1 ms = 0.55, so at half the step (as above).
    got = simulate(case, "mujoco", physics_dt=_physics_dt(friction))
    _assert_engines_agree(case, simulate(case), got)


def test_only_the_normalized_plant_matters():
    # Eqs. (15)-(17) depend on c and g·μmax alone: another mass, radius and gravity with
    # the same c and g·μmax give the same trajectory to rounding (1e-12 m: float eps
    # times the few hundred operations that differ).
    case = Case.from_specs(friction="soft-coulomb", c=2.0, x_r=1.0, output_dt=DT, duration=3.0)
    other = PhysicalParams(m=3.0, J=3.0 * 0.25**2, r=0.25, g=5.0, mu_max=0.2)
    a, b = simulate(case, "mujoco"), simulate(case, "mujoco", physical=other)
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.v_s, a.v_s, rtol=0, atol=1e-12)


def test_coulomb_sticks_in_the_discrete_step():
    # Rolling without slipping under Coulomb friction: the stuck slip stays zero up to
    # rounding (float eps·|v| ~ 1e-16 m/s; 1e-12 asserted) because the discrete hold zeroes
    # it in one step, and the traction equals hold = u/c (the 1e-16 slip times the
    # deadbeat gain 1/(c dt) = 1e3 gives 1e-13).
    case = Case.from_specs(friction="coulomb", controller="pd", x_r=1.0, output_dt=DT, duration=5.0)
    got = simulate(case, "mujoco")
    assert np.max(np.abs(got.v_s)) < 1e-12
    sim = Cart(case)
    np.testing.assert_allclose(got.f, got.u / sim.c, rtol=1e-12, atol=1e-12)


def test_control_rate_zero_order_hold():
    case = Case.from_specs(friction=FRICTIONS["soft-coulomb"], x_r=1.0, output_dt=DT, duration=2.0)
    got = simulate(case, "mujoco", control_dt=10 * DT)
    blocks = got.u[: len(got.u) // 10 * 10].reshape(-1, 10)
    assert np.all(blocks == blocks[:, :1])  # held for 10 physics steps
    assert not np.all(blocks[1:, 0] == blocks[:-1, 0])  # and updated between blocks


# --------------------------------------------------------------------------- native
def _open_loop(c: float, u: float, duration: float) -> tuple[np.ndarray, np.ndarray, Cart]:
    """Constant drive u [m/s²] on the native-contact cart; returns v, v_s per step."""
    sim = Cart(Case.from_specs(c=c, output_dt=DT, duration=duration), contact="native")
    m, d = sim.model, sim.data
    d.ctrl[0] = sim.torque_per_u * u
    n = round(duration / DT)
    v, vs = np.empty(n), np.empty(n)
    for i in range(n):
        mujoco.mj_step(m, d)
        v[i] = d.qvel[sim._iv]
        # slip on the rolling radius r − δ/2 (the contact point sits at mid-penetration δ)
        vs[i] = sim.rolling_radius * d.qvel[sim._iw] - v[i]
    return v, vs, sim


@pytest.mark.parametrize("c", [1.0, 2.0])
def test_native_rolling_acceleration_is_eq_13(c):
    u = 0.5  # needs traction u/c <= 0.5 m/s², half the limit g·μmax = 1
    v, vs, sim = _open_loop(c, u, 1.0)
    t = np.arange(1, len(v) + 1) * DT
    late = t > 0.2  # 20 contact time constants after the start
    accel = np.polyfit(t[late], v[late], 1)[0]
    # eq. (13), (m + J/r²) v̇ = τ/r, is v̇ = u/c with the model's own c. The issue asks
    # for 1%; the measured error is 2e-5, so 1e-3 is asserted.
    assert accel == pytest.approx(u / sim.c, rel=1e-3)
    # Creep: soft contacts roll with a small steady slip instead of none (#3328), measured
    # on the rolling radius: with the softer tyre-like normal of issue 24 (δ = 4e-5 m) the
    # nominal r ω − v is δ/(2r)·v = 2e-4 m/s at 1 m/s, geometry, not creep. 1e-4 m/s is
    # 0.01% of the 1 m/s reached.
    assert np.max(np.abs(vs[late])) < 1e-4


@pytest.mark.parametrize("u", [2.0, 5.0])
def test_native_slipping_acceleration_is_mu_g(u):
    v, vs, sim = _open_loop(1.0, u, 2.0)
    assert np.min(vs[len(vs) // 4 :]) > 0.1  # really sliding
    t = np.arange(1, len(v) + 1) * DT
    late = t > 0.5
    accel = np.polyfit(t[late], v[late], 1)[0]
    # Sliding, the contact force stays on the friction cone, but the cart hops: MuJoCo's
    # soft contact pushes sliding bodies apart and the wheels are off the floor part of
    # the time, with more traction while on it. The mean acceleration is μ·g within
    # 0.1% measured at u = 2 and 5 (1.2% at u = 20, docs/mujoco.md); 1% is asserted.
    assert accel == pytest.approx(sim.physical.g_mu_max, rel=0.01)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("setup", "duration"),
    [
        (dict(controller="pd", x_r=1.0), 20.0),  # Figure 5: converges
        (dict(controller="pd", x_r=5.0), 20.0),  # above the critical step: diverges
        (dict(controller="slip", u_max=10.0, x_r=50.0), 40.0),  # Figure 7: converges
    ],
    ids=["pd-1", "pd-5", "slip-50"],
)
def test_native_outcome_matches_analytic(setup, duration):
    case = Case.from_specs(friction="coulomb", output_dt=DT, duration=duration, **setup)
    expected = outcome(simulate(case))
    assert expected in ("converged", "diverged")  # the reference must decide
    assert outcome(simulate(case, "mujoco", contact="native")) == expected


# --------------------------------------------------------------------------- state
def _arrays(traj):
    return [traj.x, traj.v, traj.v_s, traj.u, traj.f, traj.v_s_hat]


def test_reset_and_restore_replay_bit_identically():
    case = Case.from_specs(
        friction="lugre",
        controller="slip",
        u_max=10.0,
        x_r=5.0,
        output_dt=DT,
        duration=1.0,
        observer="soft-coulomb:sharpness=50,scale=0.8",
    )
    sim = Cart(case)
    first = sim.run()
    snapshot = sim.get_state()
    second = sim.run()  # continues from t = 1 s
    assert sim.get_state()[1].z != snapshot[1].z  # the dynamic friction state is in it
    sim.set_state(snapshot)
    again = sim.run()
    for a, b in zip(_arrays(second), _arrays(again), strict=True):
        np.testing.assert_array_equal(a, b)
    sim.reset()
    # Extra mj_forward calls with the callback installed (what a renderer does) must not
    # advance the friction state: the callback is a pure function of the state.
    with callback.shared():
        for _ in range(5):
            mujoco.mj_forward(sim.model, sim.data)
    replay = sim.run()
    for a, b in zip(_arrays(first), _arrays(replay), strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_foreign_callback_keeps_serving_its_own_data():
    # mjtraction's dispatcher takes over MuJoCo's global callback but passes data it does
    # not know to the callback installed before it, even after a run that failed.
    seen = []

    def sentinel(m, d):
        seen.append(id(d))

    # Positive slip feedback (G3 < 0) makes the slip grow past the runaway bound: a run
    # that fails inside the step loop.
    case = Case.from_specs(
        friction="soft-coulomb", controller="slip:G1=1,G2=0,G3=-50", output_dt=DT, duration=5.0
    )
    cart = Cart(case)  # compiled before: MuJoCo compiles without callbacks
    other = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
    data = mujoco.MjData(other)
    mujoco.set_mjcb_passive(sentinel)
    try:
        with pytest.raises(SimulationError, match=r"diverged"):
            cart.run()
        seen.clear()
        mujoco.mj_step(other, data)
        assert seen == [id(data)]
        assert mujoco.get_mjcb_passive() is sentinel  # put back after the run
    finally:
        mujoco.set_mjcb_passive(None)


def test_interleaved_carts_each_get_their_own_friction():
    # Two carts stepped alternately in one thread: MuJoCo's one global callback applies
    # each cart's own traction to its own data, so each equals its solo run bit for bit.
    cases = [
        Case.from_specs(friction="soft-coulomb", output_dt=DT, duration=0.5, x_r=2.0),
        Case.from_specs(friction="lugre", controller="slip", output_dt=DT, duration=0.5),
    ]
    solo = [Cart(k).run() for k in cases]
    a, b = Cart(cases[0]), Cart(cases[1])
    xs = [[], []]
    for _ in range(500):
        for cart, x in ((a, xs[0]), (b, xs[1])):
            x.append(cart.data.qpos[cart._ix])
            cart.closed_loop_step()
    for i in range(2):
        np.testing.assert_array_equal(np.array(xs[i]), solo[i].x[:500])


@pytest.mark.slow
def test_threads_running_and_building_carts_match_serial_runs():
    # Four carts run in four threads while a fifth thread keeps compiling new ones (the
    # compiler must run without a Python callback): every run equals its serial run.
    import threading

    cases = [
        Case.from_specs(friction=f, controller="pd", x_r=x, output_dt=DT, duration=1.0)
        for f, x in (("coulomb", 1.0), ("lugre", 2.0), ("soft-coulomb", 3.0), ("friedland", 4.0))
    ]
    serial = [simulate(k, "mujoco").x for k in cases]
    got: dict[int, np.ndarray] = {}
    errors: list[BaseException] = []
    stop = threading.Event()

    def run(i):
        try:
            got[i] = simulate(cases[i], "mujoco").x
        except BaseException as e:  # reported below
            errors.append(e)

    def build():
        while not stop.is_set():
            Cart(cases[0])

    builder = threading.Thread(target=build)
    builder.start()
    threads = [threading.Thread(target=run, args=(i,)) for i in range(len(cases))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    stop.set()
    builder.join()
    assert not errors, errors
    for i, x in enumerate(serial):
        np.testing.assert_array_equal(got[i], x)


# A compiled cart steps in C with the GIL released while other threads install and remove
# the callback (Python-path runs) and build carts (no callback while compiling). A callback
# changed in the middle of the compiled thread's mj_step reaches the bindings' trampoline
# with no Python function behind it, and the bindings end the process (mju_error "Python
# exception raised"): so the check runs in a child process and asserts it lived.
_MIXED_THREADS = """
import threading, time
import numpy as np
from mjtraction import Case
from mjtraction.engines.cart import Cart

case = Case.from_specs(friction="coulomb", controller="pd", x_r=1.0, duration=0.4)
ref_c = Cart(case, compiled=True).run().x
ref_p = Cart(case, compiled=False).run().x
np.testing.assert_array_equal(ref_c, ref_p)
stop, bad = threading.Event(), []

def loop(compiled):
    while not stop.is_set():
        x = Cart(case, compiled=compiled).run().x
        if not np.array_equal(x, ref_c):
            bad.append(compiled)

threads = [threading.Thread(target=loop, args=(c,)) for c in (True, True, False)]
for t in threads:
    t.start()
time.sleep(4.0)
stop.set()
for t in threads:
    t.join()
assert not bad, bad
print("lived")
"""


@pytest.mark.slow
def test_compiled_and_python_path_carts_in_threads_do_not_end_the_process():
    import subprocess
    import sys

    r = subprocess.run(
        [sys.executable, "-c", _MIXED_THREADS], capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 0 and "lived" in r.stdout, r.stdout + r.stderr


@pytest.mark.slow
def test_one_cart_in_two_threads_is_refused():
    import threading

    cart = Cart(Case.from_specs(output_dt=DT, duration=120.0))  # about a second of work
    errors = []
    t = threading.Thread(target=cart.run)
    t.start()
    while cart.data.time == 0.0 and t.is_alive():  # wait until the run is stepping
        pass
    try:
        cart.step(0.0)
    except RuntimeError as e:
        errors.append(e)
    t.join()
    assert errors and "another thread" in str(errors[0])


def test_non_finite_state_raises():
    sim = Cart(Case.from_specs(output_dt=DT, duration=0.1))
    sim.data.qvel[sim._iv] = math.nan
    with pytest.raises(SimulationError, match="not finite"):
        sim.run()


def test_lugre_step_limit_is_refused_and_holds():
    # Explicit Euler on LuGre's presliding mode is stable for dt < (σ1 + σ2)/σ0 = 3.16 ms at
    # the default parameters (LuGre.max_stable_dt derives it). Independent check on the
    # real nonlinear kernel: the discrete slip map v ← v − dt·c·a(v, z), z ← advance(v, z)
    # started from a small slip decays just below the limit and keeps chattering above it.
    from mjtraction import LuGre

    fr = LuGre()
    limit = fr.max_stable_dt(1.0)
    assert limit == pytest.approx((fr.sigma1 + fr.sigma2) / fr.sigma0, rel=1e-12)

    def chatter(dt, n=4000):
        v, z = 1e-6, 0.0
        force, advance = fr.scalar_force(), fr.scalar_advance()
        for _ in range(n):
            a = force(v, z, 0.0, 0.0)
            z = advance(v, z, dt)
            v = v - dt * a
        return abs(v)

    assert chatter(0.95 * limit) < 1e-9  # decays
    assert chatter(1.10 * limit) > 1e-6  # grows until the nonlinearity bounds it
    case = Case.from_specs(friction="lugre", x_r=1.0, output_dt=0.004, duration=1.0)
    with pytest.raises(ValueError, match=r"physics_dt = 0.004 s.*lugre.*0.003162"):
        Cart(case, physics_dt=0.004)
    # Below the limit the MuJoCo cart agrees with the analytic engine: first-order Euler
    # at 3 ms, within dt·max|v| plus the c = 1 offset (C_ONE − 1)·x_r.
    case = Case.from_specs(friction="lugre", x_r=1.0, output_dt=0.003, duration=12.0)
    got, ref = simulate(case, "mujoco", physics_dt=0.003), simulate(case)
    tol = 0.003 * np.max(np.abs(ref.v)) + (C_ONE - 1.0) * 1.0
    assert np.max(np.abs(got.x - ref.x)) < tol


@pytest.mark.parametrize("v0", [1.0, 4.0, 16.0])
def test_native_creep_is_the_rolling_radius_plus_a_small_frictional_creep(v0):
    """What looked like creep is mostly a rolling-radius error: the wheel rests δ deep in
    its soft contact and the contact point sits at mid-penetration, so it rolls on
    r_eff = r − δ/2 (Cart.rolling_radius) and r ω − v = (δ/2) ω grows with speed. Coasting
    (no torque), r_eff ω − v is zero to rounding at every speed; under a drive that needs
    traction, what remains is the contact's frictional creep, the same at every speed."""
    from mjtraction import PlantParams, TorqueController
    from mjtraction.engines.cart import Cart

    creeps = []
    for u in (0.0, 2.0):
        case = Case(
            plant=PlantParams(c=2.0, g_mu_max=5.0), controller=TorqueController(u=u),
            x_r=0.0, v0=v0, duration=0.5, output_dt=DT,
        )  # fmt: skip
        cart = Cart(case, contact="native")
        t = cart.run()
        late = t.t > 0.2
        omega = (t.v + t.v_s) / cart.r
        corrected = cart.rolling_radius * omega[late] - t.v[late]
        delta = 2 * (cart.r - cart.rolling_radius)
        assert 1e-7 < delta < 1e-4  # [m] a soft contact's resting penetration (7.9e-5)
        nominal = t.v_s[late] / t.v[late]
        if u == 0.0:
            assert np.max(np.abs(corrected)) < 1e-12 * v0 * 10  # measured 1.4e-13 per m/s
            assert np.allclose(nominal, delta / (2 * cart.rolling_radius), rtol=1e-6)
        else:
            creeps.append(np.mean(corrected))
    # measured 4.85e-8 m/s at traction u/c = 1 m/s² (1.68e-7 before issue 24's impratio 1e6)
    assert 1e-8 < creeps[0] < 1e-6
