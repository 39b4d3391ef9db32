"""Roads, grades, resistance and brakes (mjtraction.road) on both engines, against closed forms.

Coulomb friction throughout (level K = g·μ): its sliding force is constant, so each case has
an exact answer. Tolerances: the analytic engine is an ODE solver (rtol 1e-6 by default, the
answers here are linear or quadratic in t, so it is far closer); MuJoCo injected is Euler at
dt = 1 ms, exact in v for a constant acceleration and ½·a·dt·t behind in x (its position
update uses the new velocity); MuJoCo native adds its soft contact (regularised friction, a
0.1-0.2 % effect measured here) on top.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from mjtraction import Case, Road, simulate
from mjtraction.engines.cart import Cart
from mjtraction.engines.cartmodel import C_ONE
from mjtraction.specstrings import SpecError, make_road

G = 9.81
DT = 1e-3


def coulomb_case(**kw):
    kw.setdefault("friction", "coulomb")
    kw.setdefault("x_r", 0.0)
    kw.setdefault("output_dt", DT)
    return Case.from_specs(**kw)


# --------------------------------------------------------------------------- the grade
@pytest.mark.parametrize(
    "engine, options", [("analytic", {}), ("mujoco", {}), ("mujoco", {"contact": "native"})]
)
def test_grade_above_mu_slides_at_g_sin_minus_mu_cos(engine, options):
    mu, grade, T = 0.3, 50.0, 2.0
    case = coulomb_case(controller="torque:u=0", g_mu_max=G * mu, grade=grade, duration=T)
    th = math.atan(grade / 100)
    a = -G * (math.sin(th) - mu * math.cos(th))  # [m/s²], down the slope
    t = simulate(case, engine=engine, **options)
    if engine == "analytic":
        assert t.v[-1] == pytest.approx(a * T, rel=1e-9)
        assert t.x[-1] == pytest.approx(0.5 * a * T * T, rel=1e-9)
    elif not options:
        assert t.v[-1] == pytest.approx(a * T, rel=1e-9)  # Euler: v exact
        assert abs(t.x[-1] - 0.5 * a * T * T) <= 0.5 * abs(a) * DT * T * 1.01
    else:
        assert t.v[-1] == pytest.approx(a * T, rel=2e-3)  # measured 1.3e-3 (soft cone)


@pytest.mark.parametrize(
    "engine, options", [("analytic", {}), ("mujoco", {}), ("mujoco", {"contact": "native"})]
)
def test_grade_below_mu_holds(engine, options):
    """c = 1: the wheel cannot turn (J → ∞), so a stuck tyre holds the cart. MuJoCo simulates
    c = 1 as C_ONE = 1 + m r²/J slightly above 1: the cart then rolls down without slipping at
    g sin θ (1 − 1/C_ONE), the free-rolling acceleration of eqs. (15)-(17) on a slope."""
    mu, grade, T = 0.3, 20.0, 2.0
    case = coulomb_case(controller="torque:u=0", g_mu_max=G * mu, grade=grade, duration=T)
    t = simulate(case, engine=engine, **options)
    if engine == "analytic":
        assert np.max(np.abs(t.x)) == 0.0  # held exactly: the stick force is the grade's
        return
    a = -G * math.sin(math.atan(grade / 100)) * (1 - 1 / C_ONE)
    rel = 1e-9 if not options else 1e-3  # native: the soft contact's creep on top
    assert t.v[-1] == pytest.approx(a * T, rel=rel)
    assert np.max(np.abs(t.v_s)) < 1e-5  # no slip: rolling


def test_grade_on_the_mujoco_cart_is_tilted_gravity():
    case = coulomb_case(controller="pd", grade=10.0, duration=0.1)
    g = Cart(case).model.opt.gravity
    th = math.atan(0.1)
    assert g == pytest.approx([-G * math.sin(th), 0.0, -G * math.cos(th)], rel=1e-12)


# --------------------------------------------------------------------------- the road
def test_ice_patch_bounds_the_traction_on_both_engines():
    """u = 3 spins the wheel: the traction is the level K = 1 off the patch and 0.2 on it."""
    case = coulomb_case(
        controller="torque:u=3", c=2.0, road="patch:start=0.5,length=1.5,scale=0.2", duration=3.0
    )
    for engine in ("analytic", "mujoco"):
        t = simulate(case, engine=engine)
        on = (t.x >= 0.5) & (t.x < 2.0)
        assert on.sum() > 100 and (t.x >= 2.0).any()  # crossed the whole patch
        assert np.max(np.abs(t.f[on])) <= 0.2 + 1e-12
        assert np.max(np.abs(t.f)) <= 1.0 + 1e-12
        assert np.min(t.f[on & (t.v_s > 1e-3)]) >= 0.2 - 1e-12  # sliding: exactly the level


def test_mu_jump_at_the_wheel_position_injected():
    x0 = 1.0
    case = coulomb_case(
        controller="torque:u=3", c=2.0, road=f"step:at={x0},scale=0.3", duration=2.0
    )
    for engine in ("analytic", "mujoco"):
        t = simulate(case, engine=engine)
        i = int(np.argmax(t.x >= x0))
        assert 0 < i and np.all(t.f[:i] == 1.0) and np.all(t.f[i:] == pytest.approx(0.3))


def test_mu_jump_takes_effect_in_the_same_step_native():
    """Native contact: the wheel geoms' μ is set from the road under the cart before each
    step; the contacts MuJoCo builds in that step carry it, and their force is in its cone."""
    x0, mu = 0.2, 1.0 / G
    case = coulomb_case(
        controller="torque:u=1.5", c=2.0, road=f"step:at={x0},scale=0.3", duration=1.0
    )
    cart = Cart(case, contact="native")
    m, d = cart.model, cart.data
    crossed = 0
    force = np.zeros(6)
    for _ in range(1000):
        x = float(d.qpos[cart._ix])
        cart.closed_loop_step()
        expect = mu * (0.3 if x >= x0 else 1.0)
        for i in range(d.ncon):
            assert d.contact[i].friction[0] == pytest.approx(expect, rel=1e-12)
            mujoco.mj_contactForce(m, d, i, force)
            assert math.hypot(force[1], force[2]) <= expect * force[0] * (1 + 1e-6) + 1e-12
        crossed += x >= x0
    assert crossed > 100


def test_table_road_interpolates(tmp_path):
    p = tmp_path / "road.csv"
    p.write_text("x,scale\n0,1\n10,0.5\n20,0.5\n")
    road = make_road(f"table:file={p}")
    assert road.profile(5.0) == pytest.approx(0.75)
    assert road.profile(-3.0) == 1.0 and road.profile(50.0) == 0.5
    assert np.allclose(road.profile(np.array([0.0, 10.0, 15.0])), [1.0, 0.5, 0.5])


def test_a_road_csv_with_a_utf8_bom_is_read(tmp_path):
    """Excel's "CSV UTF-8" starts with a byte-order mark; it was taken for a bad header."""
    plain, bom = tmp_path / "plain.csv", tmp_path / "bom.csv"
    plain.write_text("x,scale\n0,1\n10,0.5\n")
    bom.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes())
    assert make_road(f"table:file={bom}") == make_road(f"table:file={plain}")
    assert make_road(f"table:file={bom}").profile(5.0) == 0.75  # (1 + 0.5)/2, exact in binary


def test_a_road_csv_that_is_not_utf8_names_the_path(tmp_path):
    p = tmp_path / "road.csv"
    p.write_bytes(b"x,scale\n0,1\n10,\xff\n")
    with pytest.raises(SpecError, match=f"road file '{p}' is not a UTF-8 text CSV"):
        make_road(f"table:file={p}")


MILLION = 10**6  # MAX_TABLE_ROWS: the largest table a road takes


@pytest.fixture(scope="module")
def million_rows():
    """(x, s) of 10^6 rows: uneven spacing, scales across (0, 2]."""
    rng = np.random.default_rng(26)
    xs = np.cumsum(rng.uniform(1e-3, 0.1, MILLION)) - 2e4
    return xs, rng.uniform(0.05, 2.0, MILLION)


def _queries(xs):
    """Between rows, on rows, the two ends, beyond them, and infinities."""
    rng = np.random.default_rng(1)
    inside = rng.uniform(xs[0], xs[-1], 4000)
    on_rows = xs[rng.integers(0, len(xs), 500)]
    edges = [xs[0], xs[1], xs[-2], xs[-1], xs[0] - 1.0, xs[-1] + 1.0, -np.inf, np.inf]
    return np.concatenate([inside, on_rows, np.nextafter(on_rows, np.inf), edges])


def test_table_lookup_at_a_million_rows_is_linear_interpolation(million_rows):
    """The bisection and np.interp (the linear-interpolation reference, NumPy's own
    binary search) choose the same bracket and compute slope·(x − x_j) + s_j alike: the
    same double, so equality is exact, scalar path (one cart per step) and array path
    (lanes) both."""
    xs, ss = million_rows
    road = Road(kind="table", table=(xs, ss))
    q = _queries(xs)
    ref = np.interp(q, xs, ss)
    one_by_one = np.array([road.profile(float(x)) for x in q])
    np.testing.assert_array_equal(one_by_one, ref)
    np.testing.assert_array_equal(road.profile(q), ref)
    assert math.isnan(road.profile(math.nan))


class _CountingRows:
    """A sequence that counts how often its items are read."""

    def __init__(self, values):
        self.values, self.reads = values, 0

    def __len__(self):
        return len(self.values)

    def __getitem__(self, i):
        self.reads += 1
        return self.values[i]


def test_table_lookup_reads_log2_rows_per_step(million_rows):
    """O(log n) per step, counted: the search reads ceil(log2(n + 1)) rows at most, the
    interpolation two more (x_j, x_{j+1}); the old lookup converted all n every step."""
    from mjtraction.road import bisect_interp

    xs, ss = million_rows
    rows = _CountingRows(xs.tolist())
    s_list = ss.tolist()
    bound = math.ceil(math.log2(MILLION + 1)) + 2  # 22
    for x in _queries(xs)[::50]:
        rows.reads = 0
        got = bisect_interp(rows, s_list, float(x))
        assert rows.reads <= bound, (x, rows.reads)
        assert got == np.interp(x, xs, ss)


@pytest.mark.slow
def test_the_mujoco_cart_on_a_million_row_table_is_the_reference_run(monkeypatch):
    """The MuJoCo cart's road forces look the table up once per step, on the scalar path
    (the analytic engines take the array path, np.interp itself, tested above). Against
    the same run with every lookup done by the reference np.interp: the same doubles, so
    the trajectories are equal bit for bit. 10^6 rows over [-1, 3] m (4 µm apart, a
    rough profile): the cart crosses a new bracket every step."""
    import mjtraction.road as road_module

    rng = np.random.default_rng(3)
    xs = np.linspace(-1.0, 3.0, MILLION)
    ss = rng.uniform(0.5, 1.5, MILLION)
    case = Case.from_specs(
        friction="coulomb", controller="pd", x_r=2.0, duration=2.0,
        road=Road(kind="table", table=(xs, ss)),
    )  # fmt: skip
    ours = simulate(case, "mujoco")
    calls = []

    def reference(_xs, _ss, x):
        calls.append(x)
        return float(np.interp(x, xs, ss))

    monkeypatch.setattr(road_module, "bisect_interp", reference)
    ref = simulate(case, "mujoco")
    assert len(calls) >= 2000 and ours.x[-1] > 1.0  # a lookup per 1 ms step; it moved
    for name in ("x", "v", "v_s", "f"):
        np.testing.assert_array_equal(getattr(ours, name), getattr(ref, name))


@pytest.mark.parametrize(
    "spec, match",
    [
        ("ice", "unknown road 'ice'; allowed: uniform, patch, step, table"),
        ("patch:start=1,width=2", "unknown key.*width.*allowed: start, length, scale"),
        ("patch:scale=0", "scale must be > 0"),
        ("patch:scale=200", r"scale must be in \(0, 100\]"),
        ("table:path=x.csv", "table:file=PATH.csv"),
        ("table:file=/nonexistent/road.csv", "cannot be read"),
    ],
)
def test_bad_road_specs(spec, match):
    with pytest.raises(SpecError, match=match):
        make_road(spec)


@pytest.mark.parametrize(
    "text, match",
    [
        ("x,mu\n0,1\n1,1\n", "header row 'x,scale'"),
        ("x,scale\n0,1\n", "at least 2 rows"),
        ("x,scale\n0,1\n0,1\n", "strictly increasing"),
        ("x,scale\n0,1\n1,abc\n", "line 3: not numbers"),
        ("x,scale\n0,1\n1,-1\n", "scale must be > 0"),
    ],
)
def test_bad_road_files(tmp_path, text, match):
    p = tmp_path / "road.csv"
    p.write_text(text)
    with pytest.raises(SpecError, match=match):
        make_road(f"table:file={p}")


def test_bad_grade_and_resistance():
    with pytest.raises(ValueError, match="grade must be within ±100 %"):
        Road(grade=150.0)
    with pytest.raises(ValueError, match=r"road\.rolling must be >= 0"):
        Road(rolling=-0.01)
    with pytest.raises(ValueError, match=r"v0 \(initial speed\) must be within"):
        coulomb_case(controller="pd", v0=1e4)


# --------------------------------------------------------------------------- resistance
def test_rolling_resistance_and_drag_coast_down():
    """Coasting (no drive, c = 2, tyre rolling): v̇ = a − e and v̇_s = c(hold − a) = 0 give
    a = e/c, so v̇ = −e (1 − 1/c): with drag alone, v(t) = v0 / (1 + k v0 t), k = drag/2."""
    v0, drag, T = 10.0, 0.02, 3.0
    case = coulomb_case(controller="torque:u=0", c=2.0, g_mu_max=5.0, v0=v0, drag=drag, duration=T)
    k = drag * (1 - 1 / 2.0)
    exact = v0 / (1 + k * v0 * case.t)
    for engine, rel in (("analytic", 1e-6), ("mujoco", 2e-4)):  # Euler: O(dt) ≈ k v0 dt
        t = simulate(case, engine=engine)
        assert np.max(np.abs(t.v - exact) / exact) < rel, engine
    rolling = coulomb_case(
        controller="torque:u=0", c=2.0, g_mu_max=5.0, v0=v0, rolling=0.015, duration=T
    )
    t = simulate(rolling)
    dec = 0.015 * G * (1 - 1 / 2.0)  # tanh(v/v_roll) = 1 at v >> 0.01 m/s
    assert t.v[-1] == pytest.approx(v0 - dec * T, rel=1e-6)


# --------------------------------------------------------------------------- the brake
@pytest.mark.parametrize(
    "engine, options, tol",
    [
        ("analytic", {}, 1e-5),  # the regularised brake's creep, (c−1)gμ/k_b ≈ 5 mm/s
        ("mujoco", {}, None),  # Euler: ½·gμ·dt·t_stop behind
        ("mujoco", {"contact": "native"}, 2e-3),  # measured 5e-4 (soft contact)
    ],
)
def test_locked_wheel_stops_in_v0_squared_over_2_g_mu(engine, options, tol):
    mu, v0 = 0.5, 10.0
    case = coulomb_case(controller="brake:u=100", c=2.0, g_mu_max=G * mu, v0=v0, duration=3.0)
    t = simulate(case, engine=engine, **options)
    distance = v0**2 / (2 * G * mu)
    assert abs(t.v[-1]) < 1e-6  # stopped
    if tol is None:
        t_stop = v0 / (G * mu)
        assert abs(t.x[-1] - distance) <= 0.5 * G * mu * DT * t_stop * 1.05
    else:
        assert t.x[-1] == pytest.approx(distance, rel=tol)


@pytest.mark.parametrize(
    "engine, options", [("analytic", {}), ("mujoco", {}), ("mujoco", {"contact": "native"})]
)
def test_brake_below_locking_decelerates_at_the_rolling_rate(engine, options):
    """B = 1 < the locking torque: the brake slips at B, the tyre sticks, and the cart
    decelerates at B/c (v̇_s = 0 with hold = −B/c)."""
    v0, B, c, T = 10.0, 1.0, 2.0, 3.0
    case = coulomb_case(controller=f"brake:u={B}", c=c, g_mu_max=5.0, v0=v0, duration=T)
    t = simulate(case, engine=engine, **options)
    rel = 2e-5 if options else 1e-9  # native: measured 1e-5 (frictionloss is a soft constraint)
    assert t.v[-1] == pytest.approx(v0 - B / c * T, rel=rel)
    # The logged slip is r ω − v with the nominal r; native contact rolls on r − δ/2, so
    # rolling shows (δ/2r)·r ω of geometry (4e-3 m/s at 10 m/s with issue 24's softer
    # normal, δ = 7.9e-5 m): the tyre sticks when the slip on the rolling radius is ~0.
    if options:
        cart = Cart(case, **options)
        geometry = (t.v + t.v_s) * (1.0 - cart.rolling_radius / cart.r)
    else:
        geometry = 0.0
    assert np.max(np.abs(t.v_s - geometry)) < 1e-3


def test_the_batched_mujoco_engine_runs_roads_compiled_only():
    """A road runs on the batched engine's compiled loop (the scalar step: the per-case
    Python run bit for bit); its NumPy loop refuses it with the reason."""
    from mjtraction import simulate_batch
    from mjtraction.engines.cart import Cart

    case = coulomb_case(controller="pd", grade=5.0, duration=0.1)
    res = simulate_batch([case], "mujoco")
    assert res.path == "compiled"
    np.testing.assert_array_equal(np.asarray(res.x)[0], Cart(case, compiled=False).run().x)
    with pytest.raises(ValueError, match="paper's road and a drive only"):
        simulate_batch([case], "mujoco", compiled=False)


# --------------------------------------------------------------------------- the CLI
@pytest.mark.parametrize(
    "argv, msg",
    [
        (["--grade", "150"], "grade must be within ±100 %"),
        (["--road", "ice"], "unknown road 'ice'"),
        (["--road", "table:file=/nonexistent.csv"], "cannot be read"),
        (["--controller", "brake:u=-1"], "brake.u"),
        (["--v0", "1e9"], "v0 (initial speed)"),
        (["--rolling", "-1"], "road.rolling"),
    ],
)
def test_cli_bad_road_input_exits_2_and_writes_nothing(argv, msg, tmp_path, capsys):
    from mjtraction.cli import main

    out = tmp_path / "o.csv"
    assert main(["simulate", *argv, "--out", str(out)]) == 2
    assert msg in capsys.readouterr().err
    assert not out.exists()


def test_cli_brake_from_v0_reports_the_run_not_a_verdict(tmp_path, capsys):
    from mjtraction.case import Trajectory
    from mjtraction.cli import main

    out = tmp_path / "b.csv"
    argv = ["simulate", "--controller", "brake:u=100", "--c", "2", "--g-mu-max", "4.905"]
    assert (
        main([*argv, "--v0", "10", "--duration", "3", "--output-dt", "0.001", "--out", str(out)])
        == 0
    )
    said = capsys.readouterr().out
    assert said.startswith("ran: x(3 s) = 10.19") and "diverged" not in said
    cols = Trajectory.load_columns(out)
    assert cols["v"][0] == 10.0 and abs(cols["v"][-1]) < 1e-6


# --------------------------------------------------------------------------- reversing
@pytest.mark.parametrize("name", sorted(__import__("mjtraction").friction.FRICTION_MODELS))
def test_reversing_crosses_zero_both_ways_on_every_model(name):
    """From v0 = 3 m/s a reverse drive −U stops the cart and backs it up, +U brings it
    forward again, −U once more: v and v_s cross zero in both directions (with U above
    c·level the wheel slips both ways; the hysteresis model's traction dies at large slip,
    so it gets a U that keeps the slip moderate). MuJoCo converges to the analytic engine
    at first order in its step: halving dt halves the largest position difference."""
    from mjtraction import PlantParams, TorqueController
    from mjtraction.specstrings import make_friction

    U = 3.5 if name == "hysteresis" else 4.5
    table = TorqueController(
        times=(0.0, 2.5, 2.51, 6.0, 6.01, 7.0, 7.01), values=(-U, -U, U, U, -U, -U, 0.0)
    )
    case = Case(
        plant=PlantParams(c=2.0, g_mu_max=2.0),
        friction=make_friction(name, 2.0),
        controller=table,
        x_r=0.0,
        v0=3.0,
        duration=9.0,
        output_dt=DT,
    )
    a = simulate(case, "analytic")
    m1 = simulate(case, "mujoco")
    m2 = simulate(case, "mujoco", physics_dt=DT / 2)

    def crossings(s):
        sign = np.sign(s[np.abs(s) > 1e-3])
        return int((np.diff(sign) > 0).sum()), int((np.diff(sign) < 0).sum())

    for t in (a, m1):
        up, down = crossings(t.v)
        assert up >= 1 and down >= 1, "v"
        up, down = crossings(t.v_s)
        assert up >= 1 and down >= 1, "v_s"
    e1, e2 = np.max(np.abs(a.x - m1.x)), np.max(np.abs(a.x - m2.x))
    assert e1 < 0.03  # measured 0.008-0.022 m over 9 s and ~25 m of travel
    assert e2 < 0.6 * e1  # measured 0.47-0.50: first order
