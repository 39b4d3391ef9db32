"""Extension points (mjtraction.registry): a plug-in by decorator, by ``module:Name`` and by an
installed package's entry points, as the API and the CLI see it; broken and unknown names.

The installed-looking package is docs/examples/tyrelab (the worked example of
docs/extending.md) copied into tmp_path with a ``*.dist-info`` whose entry_points.txt is
written from that example's pyproject.toml, so the example and the test cannot drift apart.
"""

from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from mjtraction.errors import PluginError, SpecError
from mjtraction.friction import FRICTION_MODELS, Coulomb
from mjtraction.registry import register, register_friction, register_road, split_reference
from mjtraction.road import PROFILES, Patch, Profile, Road, Step, Table, bisect_interp
from mjtraction.specstrings import CONTROLLERS, make_controller, make_friction, make_road
from mjtraction.studies import scenarios

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "docs" / "examples" / "tyrelab"


# ------------------------------------------------------------------ an installed-looking package
def _install(site: Path, name: str, module_source: str, points: dict[str, dict[str, str]]) -> Path:
    """``name``.py and name-0.1.0.dist-info (METADATA, entry_points.txt) in ``site``."""
    site.mkdir(exist_ok=True)
    (site / f"{name}.py").write_text(module_source)
    info = site / f"{name}-0.1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1.0\n")
    text = "".join(
        f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items()) + "\n"
        for group, eps in points.items()
    )
    (info / "entry_points.txt").write_text(text)
    return site


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """tyrelab installed (by metadata) and a broken plug-in package beside it."""
    site = tmp_path_factory.mktemp("site")
    project = tomllib.loads((EXAMPLE / "pyproject.toml").read_text())
    _install(
        site, "tyrelab", (EXAMPLE / "tyrelab.py").read_text(), project["project"]["entry-points"]
    )
    broken = "raise ImportError('tyre tables missing')\n"
    _install(site, "brokenlab", broken, {"mjtraction.friction": {"broken": "brokenlab:Tyre"}})
    return site


def _cli(site: Path, *argv: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(site)])
    env["MPLBACKEND"] = "Agg"
    return subprocess.run(
        [sys.executable, "-m", "mjtraction.cli", *argv],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=300,
    )


@pytest.mark.slow
def test_installed_plugins_run_from_the_cli(site, tmp_path):
    # An installed package's friction, law and road, by their entry-point names alone: the
    # CLI imports nothing of it until the names are looked up.
    out = tmp_path / "run.csv"
    res = _cli(
        site, "simulate", "--engine", "mujoco", "--g-mu-max", "9.81", "--c", "2",
        "--friction", "burckhardt3:c1=1.2", "--controller", "pi-slip:request=8",
        "--road", "ramp:start=0.5,length=2,s0=0.5", "--control-dt", "0.001",
        "--duration", "1.0", "--out", str(out), cwd=tmp_path,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    header = out.read_text().splitlines()[0].split(",")
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    x, u = rows[:, header.index("x")], rows[:, header.index("u")]
    assert x[-1] > 0.5  # it launched onto the ramp
    assert u.max() <= 8.0 + 1e-12 and u.min() >= 0.0  # the PI law's clamp to [0, request]
    # The scenario entry point: listed and run by name, its own specs through the others.
    res = _cli(site, "scenario", "list", cwd=tmp_path)
    assert res.returncode == 0 and "wet-to-dry" in res.stdout, res.stderr
    res = _cli(site, "scenario", "run", "wet-to-dry", "--engine", "mujoco", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    time_to = float(
        next(ln.split()[1] for ln in res.stdout.splitlines() if ln.startswith("time_to"))
    )
    # The traction is at most its peak, level = g_mu_max = 9.81 m/s² (less on the wet
    # part), so 30 m from rest take at least sqrt(2·30/9.81) s; NaN (never) fails both.
    assert math.sqrt(2 * 30 / 9.81) <= time_to < 6.0


@pytest.mark.slow
def test_bench_control_takes_a_plugin_controller(site, tmp_path):
    out = tmp_path / "bench.csv"
    res = _cli(
        site, "bench-control", "--out", str(out), "--scenarios", "wet-to-dry",
        "--engines", "mujoco", "--controllers", "tcs", "--controller", "mine=pi-slip:request=8",
        "--controller", "tyrelab:PISlip:request=8,Kp=10", "--jobs", "1", "--no-progress",
        "--samples", "1",  # one row per controller (the default is 5 Monte-Carlo runs per cell)
        cwd=tmp_path,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    import csv

    rows = list(csv.DictReader(out.open()))
    assert sorted(r["controller"] for r in rows) == sorted(
        ["tcs", "mine", "tyrelab:PISlip:request=8,Kp=10"]
    )
    assert [r["status"] for r in rows] == ["ok"] * 3


@pytest.mark.slow
@pytest.mark.parametrize(
    "argv, words",
    [
        (
            ["--friction", "broken"],
            ["friction plug-in 'broken'", "brokenlab", "tyre tables missing"],
        ),
        (["--friction", "nosuch"], ["unknown friction 'nosuch'", "coulomb", "burckhardt3"]),
        (["--road", "nosuch"], ["unknown road 'nosuch'", "patch", "ramp"]),
        (["--controller", "tyrelab:Nope"], ["tyrelab", "has no 'Nope'"]),
        (["--engine", "warp"], ["unknown engine 'warp'", "analytic, mujoco"]),
    ],
)
def test_bad_plugins_are_one_line_exit_2(site, tmp_path, argv, words):
    res = _cli(site, "simulate", *argv, "--out", str(tmp_path / "x.csv"), cwd=tmp_path)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    for w in words:
        assert w in lines[0]
    assert not (tmp_path / "x.csv").exists()


def test_entry_points_are_read_lazily(site, monkeypatch):
    # In-process: names listed from the metadata without importing the plug-in; the import
    # happens on lookup, and a broken one is a PluginError naming it and its cause.
    monkeypatch.syspath_prepend(str(site))
    FRICTION_MODELS.refresh()
    try:
        assert "burckhardt3" in FRICTION_MODELS and "broken" in list(FRICTION_MODELS)
        assert "brokenlab" not in sys.modules
        with pytest.raises(PluginError, match=r"'broken' \(brokenlab:Tyre, from brokenlab 0.1.0\)"):
            FRICTION_MODELS["broken"]
        assert FRICTION_MODELS.lookup("coulomb") is Coulomb  # built-ins unaffected
    finally:
        monkeypatch.undo()
        FRICTION_MODELS.refresh()
    assert "broken" not in FRICTION_MODELS


# ------------------------------------------------------------------ decorator and module:Name
@dataclass(frozen=True)
class _Tanh(Coulomb):
    """A trivial subclass: a user's model inherits everything."""

    name: ClassVar[str] = "test-tanh"


def test_decorator_registration_and_refusals():
    register_friction("test-tanh")(_Tanh)
    try:
        f = make_friction("test-tanh:scale=0.5,eps=0.01", 2.0)
        assert type(f) is _Tanh and f.level == 1.0 and f.eps == 0.01
        assert "test-tanh" in FRICTION_MODELS.known()
        with pytest.raises(ValueError, match="registered already"):
            register("friction", "test-tanh", _Tanh)
        with pytest.raises(SpecError, match=r"unknown key.*bogus.*allowed: scale, stiction"):
            make_friction("test-tanh:bogus=1")
    finally:
        FRICTION_MODELS.unregister("test-tanh")
    assert "test-tanh" not in FRICTION_MODELS
    with pytest.raises(ValueError, match="'coulomb' is a built-in's name"):
        register_friction("coulomb")(_Tanh)
    with pytest.raises(ValueError, match="not a friction model"):
        register_friction("test-bad")(int)
    with pytest.raises(ValueError, match="not a controller"):
        CONTROLLERS.register("test-bad", _Tanh)
    with pytest.raises(ValueError, match="without ':' or ','"):
        register_friction("a:b")(_Tanh)


_MODULE = """
from dataclasses import dataclass
from typing import ClassVar
from mjtraction.road import Profile
from mjtraction.control.laws import PDController

@dataclass(frozen=True)
class Wave(Profile):
    amp: float = 0.5
    name: ClassVar[str] = "wave"
    def mu_scale(self, x):
        import numpy as np
        return 1.0 + self.amp * np.sin(x)

@dataclass(frozen=True)
class Gentle(PDController):
    name: ClassVar[str] = "gentle"
"""


def test_module_reference(tmp_path, monkeypatch):
    (tmp_path / "userlaws.py").write_text(_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    road = make_road("userlaws:Wave:amp=0.25", grade=2.0)
    assert road.kind == "wave" and road.grade == 2.0
    assert road.profile(math.pi / 2) == pytest.approx(1.25, abs=1e-15)
    law = make_controller("userlaws:Gentle:G1=2", u_max=3.0)
    assert type(law).__name__ == "Gentle" and law.G1 == 2.0 and law.u_max == 3.0
    with pytest.raises(PluginError, match="module 'userlaws' has no 'Nope'"):
        make_road("userlaws:Nope")
    with pytest.raises(PluginError, match=r"cannot import 'no_such_pkg\.tyres': ModuleNot"):
        make_friction("no_such_pkg.tyres:X")
    with pytest.raises(PluginError, match="not a road profile"):
        make_road("userlaws:Gentle")


def test_saved_case_with_a_plugin_loads_back(tmp_path, monkeypatch):
    # A case file naming a plug-in's class is rebuilt once that class is registered (the
    # user installed or imported it); before, it is refused like any foreign class.
    from mjtraction import Case
    from mjtraction.files.caseio import case_from_dict, case_to_dict

    (tmp_path / "userroads.py").write_text(_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    case = Case.from_specs(road="userroads:Wave:amp=0.25", x_r=2.0)
    doc = case_to_dict(case)
    with pytest.raises(ValueError, match="not one of mjtraction's own or a registered"):
        case_from_dict(doc)
    register_road("test-wave")(type(case.road.friction_profile))
    try:
        assert case_from_dict(doc) == case
    finally:
        PROFILES.unregister("test-wave")


@pytest.mark.parametrize(
    "text, ref, rest",
    [
        ("mypkg.tyres:Burckhardt:c1=1.2", "mypkg.tyres:Burckhardt", "c1=1.2"),
        ("mod:Name", "mod:Name", ""),
        ("pd:G1=1", None, "pd:G1=1"),
        ("table:file=C:/road.csv", None, "table:file=C:/road.csv"),
        ("coulomb", None, "coulomb"),
    ],
)
def test_split_reference(text, ref, rest):
    assert split_reference(text) == (ref, rest)


# ------------------------------------------------------------------ road profiles as objects
def test_builtin_profiles_are_registered_objects():
    assert [PROFILES[n] for n in ("uniform", "patch", "step", "table")] == [
        type(Road().friction_profile), Patch, Step, Table,
    ]  # fmt: skip
    legacy = Road(kind="patch", start=2.0, length=3.0, scale=0.5, grade=1.0)
    assert legacy.friction_profile == Patch(2.0, 3.0, 0.5)
    same = Road(mu_profile=Patch(2.0, 3.0, 0.5), grade=1.0)
    x = np.array([1.9, 2.0, 4.99, 5.0])
    np.testing.assert_array_equal(legacy.level_scale(x), same.level_scale(x))
    assert same.kind == "patch" and same.describe() == legacy.describe()
    assert dataclasses.replace(same, grade=3.0).friction_profile == Patch(2.0, 3.0, 0.5)
    with pytest.raises(ValueError, match="parameters on the profile"):
        Road(mu_profile=Patch(2.0), scale=0.5)
    with pytest.raises(ValueError, match=r"mu_profile must be a mjtraction\.road\.Profile"):
        Road(mu_profile="patch")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"Road\(mu_profile=...\)"):
        Road(kind="ramp")


def _profiles_and_points():
    rng = np.random.default_rng(3)
    xs = tuple(np.cumsum(rng.uniform(0.1, 2.0, 40)))
    ss = tuple(rng.uniform(0.05, 2.0, 40))
    q = [*rng.uniform(-5.0, xs[-1] + 5.0, 300), xs[0], xs[7], xs[-1], -math.inf, math.inf]
    profiles = [Table(xs, ss), Patch(3.0, 4.0, 0.2), Step(5.0, 0.3), Road().friction_profile]
    return profiles, q


def _want(prof, x):
    # the table's reference is bisect_interp (np.interp's bracket and arithmetic)
    return bisect_interp(prof.xs, prof.ss, x) if isinstance(prof, Table) else prof.mu_scale(x)


def test_profile_kernels_match_their_profiles():
    # The scalar kernels the compiled loops call give the same double as the Python profile.
    profiles, q = _profiles_and_points()
    for prof in profiles:
        fn, p = prof.mu_scale_kernel()
        for x in q:
            assert fn(float(x), p) == _want(prof, x), (prof, x)
    fn, p = profiles[0].mu_scale_kernel()
    assert math.isnan(fn(math.nan, p))


@pytest.mark.slow  # four numba compilations: about 10 s on a loaded 2-core machine
def test_profile_kernels_compile_with_numba():
    numba = pytest.importorskip("numba")
    profiles, q = _profiles_and_points()
    for prof in profiles:
        fn, p = prof.mu_scale_kernel()
        jit = numba.njit(fn)
        for x in q:
            assert jit(float(x), p) == _want(prof, x), (prof, x)


def test_kernel_only_profile_gets_mu_scale():
    @dataclass(frozen=True)
    class Halves(Profile):
        name: ClassVar[str] = "halves"

        def mu_scale_kernel(self):
            return (lambda x, p: p[0] if x < 0.0 else p[1]), np.array([0.5, 1.0])

    register_road("test-halves")(Halves)
    try:
        road = make_road("test-halves")
        assert road.profile(-1.0) == 0.5 and road.profile(1.0) == 1.0
        np.testing.assert_array_equal(road.profile(np.array([[-1.0, 2.0]])), [[0.5, 1.0]])
    finally:
        PROFILES.unregister("test-halves")


def test_scenario_registration(tmp_path):
    (tmp_path / "my-launch.toml").write_text(
        'description = "d"\nkind = "accelerate"\ncontroller = "tcs:request=8"\n'
        '[case]\nroad = "patch:start=1,length=2,scale=0.5"\ncontrol_dt = 0.001\n'
    )
    scenarios.SCENARIOS.register("my-launch", tmp_path / "my-launch.toml")
    try:
        assert "my-launch" in scenarios.names()
        sc = scenarios.load("my-launch")
        assert sc.name == "my-launch" and sc.make_case().road.friction_profile == Patch(
            1.0, 2.0, 0.5
        )
    finally:
        scenarios.SCENARIOS.unregister("my-launch")
    with pytest.raises(
        ValueError, match="unknown scenario 'my-launch'; allowed: brake-cobblestones"
    ):
        scenarios.load("my-launch")
    with pytest.raises(ValueError, match="built-in function sqrt>, not a Scenario"):
        scenarios.load("math:sqrt")  # a builtin named by module:Name is never called
    (tmp_path / "bad.toml").write_text('kind = "accelerate"\n')
    with pytest.raises(ValueError, match=r"scenario file .*bad\.toml"):
        scenarios.SCENARIOS.register("bad", tmp_path / "bad.toml")


@pytest.mark.slow  # the example's kernel compiles to a ufunc on first use: about 4 s here
def test_example_plugins_equal_the_builtins_they_mirror(site, monkeypatch):
    # The worked example's Burckhardt is the same curve as the built-in (its own code):
    # equal to rounding (the built-in uses expm1), and its peak is the level.
    monkeypatch.syspath_prepend(str(site))
    import importlib

    tyrelab = importlib.import_module("tyrelab")
    try:
        from mjtraction.friction import Burckhardt

        mine, ref = tyrelab.Burckhardt3(level=9.81), Burckhardt(level=9.81)
        vs = np.linspace(-12.0, 12.0, 241)
        v = np.full_like(vs, 10.0)
        np.testing.assert_allclose(mine.force(vs, v=v), ref.force(vs, v=v), rtol=1e-13, atol=1e-13)
        lam = math.log(1.2801 * 23.99 / 0.52) / 23.99
        assert mine.force(np.array([lam * 10.0]), v=np.array([10.0]))[0] == pytest.approx(
            9.81, rel=1e-14
        )
    finally:
        for kind, name in (("friction", "burckhardt3"), ("controllers", "pi-slip"),
                           ("roads", "ramp"), ("scenarios", "wet-to-dry")):  # fmt: skip
            from mjtraction.registry import registry

            registry(kind).unregister(name)
        sys.modules.pop("tyrelab", None)


def test_engine_registration():
    # An engine of one's own (here the analytic engine under another name) is what simulate
    # and the CLI run by that name; anything but an Engine is refused by name.
    from mjtraction import Case, simulate
    from mjtraction.engines import ENGINES, Engine
    from mjtraction.registry import register_engine

    mine = dataclasses.replace(ENGINES["analytic"], name="test-engine")
    register_engine("test-engine", mine)
    try:
        case = Case.from_specs(friction="soft-coulomb", duration=0.5)
        a, b = simulate(case, "analytic"), simulate(case, "test-engine")
        np.testing.assert_array_equal(a.x, b.x)
        with pytest.raises(ValueError, match=r"unknown option.*bogus.*test-engine"):
            simulate(case, "test-engine", bogus=1)
    finally:
        ENGINES.unregister("test-engine")
    with pytest.raises(ValueError, match=r"not an mjtraction\.engines\.Engine"):
        register_engine("test-bad", Engine)


def test_a_registered_engine_sweeps_and_benchmarks():
    # An engine of one's own runs in sweeps (its batched entry and -per-case) and in the
    # benchmark. Here the analytic engine under another name (in the benchmark with its own
    # default max_step, which the benchmark gives the built-in by option): the same numbers.
    from mjtraction import Case
    from mjtraction.engines import ENGINES
    from mjtraction.registry import register_engine
    from mjtraction.studies import benchmark
    from mjtraction.studies.benchmark.runs import ANALYTIC_MAX_STEP
    from mjtraction.studies.sweep import Grid, SerialExecutor, sweep

    analytic = ENGINES["analytic"]

    def run_batch(cases, **options):
        options.setdefault("max_step", ANALYTIC_MAX_STEP)
        return analytic.run_batch(cases, **options)

    register_engine("test-engine", dataclasses.replace(analytic, name="test-engine"))
    register_engine("test-bench", dataclasses.replace(analytic, name="test-bench",
                                                      run_batch=run_batch))  # fmt: skip
    try:
        base = Case.from_specs(friction="coulomb", controller="pd", duration=8.0)
        grid = Grid.of({"x_r": [1.0, 4.5]})
        for mine, ref in (("test-engine", "analytic"), ("test-engine-per-case",
                                                          "analytic-per-case")):  # fmt: skip
            got, want = (
                sweep(base, grid, engine=e, executor=SerialExecutor(), progress=False)
                for e in (mine, ref)
            )
            for k in ("outcome", "settling_time", "overshoot", "peak_slip", "final_error"):
                np.testing.assert_array_equal(got[k].values, want[k].values, err_msg=k)
        rows = benchmark.bench(
            {"tcs": benchmark.CONTROLLERS["tcs"]}, ["launch-snow"], ("analytic", "test-bench"),
            samples=1, duration=1.0, executor=SerialExecutor(), progress=False,
        )  # fmt: skip
        by = {r["engine"]: r for r in rows}
        assert set(by) == {"analytic", "test-bench"}
        mine = by["test-bench"]
        assert mine["status"] == "ok" and mine["path"].startswith("batch")
        floats = [k for k, v in by["analytic"].items() if isinstance(v, float) and k != "wall_s"]
        assert len(floats) > 5  # the metrics are there to compare
        for k in floats:
            v = by["analytic"][k]
            assert mine[k] == v or (math.isnan(v) and math.isnan(mine[k])), k
    finally:
        ENGINES.unregister("test-engine")
        ENGINES.unregister("test-bench")
    with pytest.raises(ValueError, match="unknown sweep engine 'test-engine'"):
        sweep(base, grid, engine="test-engine", executor=SerialExecutor(), progress=False)
