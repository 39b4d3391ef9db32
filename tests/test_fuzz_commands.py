"""Fuzzing ``critical-step``, ``sweep`` and ``video`` (hypothesis, bounded), as
tests/test_fuzz_cli.py fuzzes ``simulate``: output paths included (a folder as the output, a
parent that is a file, a missing folder, a read-only folder, 255- and 256-byte names, bad
suffixes). Every input ends in exit 0, 1 or 2 with no traceback; an exit-2 message names an
option or parameter the user gave; a failed command leaves no output and no temp file, a
finished one leaves all of its outputs (all or none); no example runs longer than
``LIMIT_S`` (a SIGALRM guard fails it, so a hang fails the test instead of blocking).

Commands run in-process through ``mjtraction.cli.main``; values are drawn mostly outside
their ranges or tiny, except for sweep, whose examples are mostly (70 %) valid sweeps that
really run (so the run, store and output paths are fuzzed too, not only the checks) and whose
files are read back. Durations are seconds, grids a few cases, videos a few frames of
64×48 px. Videos render for real with MUJOCO_GL=egl when this process can still select it
(mujoco not yet imported with another backend) and a GL context opens; otherwise the
renderer is replaced by a stub that writes the file through the same atomic path, after
every argument check (those all run before rendering), and the test says so in its name.
``FUZZ_EXAMPLES`` (environment) raises the number of examples for a longer local run.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import signal
import sys
from datetime import timedelta
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

if "mujoco" not in sys.modules:
    os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco

from mjtraction.cli import main  # noqa: E402
from mjtraction.files.atomic import TEMP_MARK  # noqa: E402

pytestmark = pytest.mark.skipif(os.name != "posix", reason="SIGALRM guard")

LIMIT_S = 60  # one example, wall clock [s]: the largest valid draws take ~5 s here
EXAMPLES = int(os.environ.get("FUZZ_EXAMPLES", "40"))
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=timedelta(seconds=LIMIT_S),
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


class Hang(BaseException):
    """An example ran past LIMIT_S (a BaseException: no command may swallow it)."""


@contextlib.contextmanager
def time_limit(seconds: float):
    def ring(signum, frame):
        raise Hang(f"no exit within {seconds} s")

    previous = signal.signal(signal.SIGALRM, ring)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def pick(valid: list[str], bad: list[str]):
    """Mostly (85 %) a valid value, so that examples get past validation and run."""
    return st.one_of(*[st.sampled_from(valid)] * 6, st.sampled_from(bad))


def _fmt(x: float) -> str:
    return repr(x) if math.isfinite(x) else str(x)


NUMBERS = st.one_of(
    *[st.sampled_from(["1", "0.5", "2", "3"])] * 3,
    st.floats(allow_nan=True, allow_infinity=True, width=64).map(_fmt),
    st.sampled_from(["0", "-0.0", "1e-300", "-1e-300", "1e300", "5e-324", "-1"]),
)
DURATIONS = pick(["0.5", "1", "2"], ["-1", "nan", "0", "inf", "1e-9"])
SPECS = st.one_of(
    st.tuples(
        st.just("--friction"),
        st.sampled_from(["coulomb", "soft-coulomb", "lugre", "reset-integrator", "bogus"]),
        st.sampled_from(["scale", "sharpness", "z_max", "nope"]),
        NUMBERS,
    ),
    st.tuples(
        st.just("--controller"),
        st.sampled_from(["pd", "slip", "torque", "tcs"]),
        st.sampled_from(["G1", "G2", "G3", "u"]),
        NUMBERS,
    ),
).map(lambda t: [t[0], f"{t[1]}:{t[2]}={t[3]}"])


@st.composite
def case_args(draw, mujoco: bool = True):
    args = ["--duration", draw(DURATIONS)]
    for opt in ("--step", "--c", "--g-mu-max", "--u-max"):
        if draw(st.integers(0, 3)) == 0:
            args += [opt, draw(NUMBERS)]
    if draw(st.booleans()):
        args += draw(SPECS)
    if mujoco and draw(st.integers(0, 5)) == 0:
        args += ["--engine", "mujoco"]
        if draw(st.booleans()):
            args += ["--contact", draw(st.sampled_from(["native", "injected"]))]
    return args


# ------------------------------------------------------------------ output paths
PATH_KINDS = ("ok", "suffix", "folder", "parent-file", "missing", "read-only", "255", "256")
PATHS = pick(["ok"], list(PATH_KINDS))


def make_path(root: Path, kind: str, suffix: str) -> Path:
    """An output path of ``kind`` under the empty folder ``root`` (made here)."""
    if kind == "ok":
        return root / f"out{suffix}"
    if kind == "suffix":
        return root / "out.txt"
    if kind == "folder":
        (root / f"adir{suffix}").mkdir()
        return root / f"adir{suffix}"
    if kind == "parent-file":
        (root / "afile").write_text("")
        return root / "afile" / f"x{suffix}"
    if kind == "missing":
        return root / "missing" / f"x{suffix}"
    if kind == "read-only":  # root writes anyway: then it is an ordinary output
        (root / "ro").mkdir()
        (root / "ro").chmod(0o555)
        return root / "ro" / f"x{suffix}"
    n = int(kind) - len(suffix)
    return root / ("x" * n + suffix)


def _files(root: Path) -> set[Path]:
    return {p for p in root.rglob("*") if p.is_file()}


def run(argv: list[str], capsys) -> tuple[int, str]:
    with time_limit(LIMIT_S):
        try:
            code = main(argv)
        except SystemExit as e:  # argparse's own usage errors
            code = e.code
    return code, capsys.readouterr().err


def _names(argv: list[str]) -> set[str]:
    """What an exit-2 message may call an option of argv: its name with or without dashes,
    with underscores, the keys and names of its SPEC values."""
    names = set()
    for tok in argv:
        if tok.startswith("--"):
            name = tok[2:].split("=")[0]
            names |= {name, name.replace("-", "_"), f"--{name}"}
        else:
            names |= {w for w in re.split(r"[:=,.]", tok) if re.fullmatch(r"[A-Za-z_]\w*", w)}
    names |= {"x_r", "duration", "output_dt"}  # --step's and the run's parameter names
    if "c" in names:  # a bare 'c' would match any message
        names |= {"c =", "c must", "--c"}
    return names - {"", "c"}


def check(argv: list[str], code, err: str, outputs: list[Path], root: Path, before: set[Path]):
    hypothesis.event(f"exit {code}")
    assert code in (0, 1, 2), (argv, code, err)
    assert "Traceback" not in err, (argv, err)
    left = _files(root) - before
    assert not [p for p in left if TEMP_MARK in p.name], (argv, left)
    if code == 0:
        assert all(p.is_file() for p in outputs), (argv, "missing output", err)
    else:
        assert err.strip(), (argv, "a failure says why")
        assert not (left & set(outputs)), (argv, "a failed command left outputs", left)
    if code == 2:
        low = err.lower()
        assert any(re.search(rf"(?<![\w-]){re.escape(n.lower())}(?!\w)", low)
                   for n in _names(argv)), (argv, err)  # fmt: skip


# ------------------------------------------------------------------ critical-step
@st.composite
def critical_step_args(draw):
    args = ["critical-step", *draw(case_args())]
    if draw(st.booleans()):
        args += ["--rtol", draw(st.sampled_from(["0", "-1", "nan", "inf", "5e-324", "1", "2",
                                                 "1e-13", "0.1", "0.5", "0.3"]))]  # fmt: skip
    if draw(st.booleans()):
        args += ["--start", draw(st.one_of(NUMBERS, st.sampled_from(["1e7", "2", "0.5"])))]
    if "--rtol" not in args:  # the default 1e-4 bisects long: keep the valid ones short
        args += ["--rtol", "0.2"]
    return args


@FUZZ
@given(args=critical_step_args())
def test_critical_step_never_tracebacks_or_hangs(args, tmp_path_factory, capsys):
    root = tmp_path_factory.mktemp("fuzz")
    code, err = run(args, capsys)
    check(args, code, err, [], root, set())


# ------------------------------------------------------------------ sweep
# Mostly (SWEEP_VALID) a valid sweep that really runs: 1-6 cases of 0.5-3 s on a random
# valid base case, grid axes of every form the CLI takes (v1,v2 / a:b:n / log:a:b:n) over
# parameters that case has, every result suffix, --plot on two axes, --store (sometimes
# resumed by a second run), --chunk-size; otherwise the same with one thing broken. A sweep
# that finishes must leave files that read back with the grid's shape.
SWEEP_VALID = 0.7
CONTROLLERS = {  # SPEC: its sweepable fields with a valid range each
    "pd": {"G1": (0.5, 3), "G2": (0.5, 5), "u_max": (2, 20)},
    "pd:G1=1,G2=2": {"G1": (0.5, 3), "G2": (0.5, 5)},
    "slip": {"G1": (0.5, 3), "G2": (1, 8), "G3": (5, 40)},
    "slip:G3=10": {"G3": (5, 40), "u_max": (2, 20)},
    "torque:u=0.5": {"u": (0.1, 2)},
}
FRICTIONS = {
    "coulomb": {"scale": (0.3, 1.5)},
    "coulomb:scale=0.8": {"scale": (0.3, 1.5)},
    "soft-coulomb": {"scale": (0.3, 1.5), "sharpness": (10, 200)},
    "soft-coulomb:scale=0.8,sharpness=50": {"sharpness": (10, 200)},
    "lugre": {"scale": (0.5, 1.5)},
}
PLANT = {"x_r": (0.2, 5), "plant.c": (1, 3), "plant.g_mu_max": (0.5, 2)}
OBSERVER = {"observer.K2": (0.5, 2), "observer.scale": (0.5, 1.2)}
BROKEN_GRIDS = ["x_r=", "foo=1", "x_r=1:2:1000000000", "plant.c=2e4", "x_r=nan,1",
                "controller.G9=1,2", "x_r=1:2:0", "observer.K2=1,2", "x_r=1,1",
                "x_r=log:-1:1:2", "x_r=1:2", "plant.c=0.5,1", "friction.scale=-1,1",
                "duration=1,2", "x_r=1:2:1.5", "=1,2", "x_r=a,b"]  # fmt: skip
BREAKS = ("out", "plot", "grid", "twice", "option", "one-axis-plot", "store-file",
          "scheduler", "native")  # fmt: skip


@st.composite
def axis_values(draw, lo: float, hi: float, most: int) -> tuple[str, int]:
    """One axis's VALUES text in [lo, hi]: 1 to ``most`` distinct points, and how many."""
    n = draw(st.integers(1, most))
    form = draw(st.sampled_from(["list", "lin", "log"]))
    ks = draw(st.lists(st.integers(0, 20), min_size=n, max_size=n, unique=True))
    vals = [lo + k * (hi - lo) / 20 for k in ks]
    if form == "list" or n == 1:
        return ",".join(f"{v:g}" for v in vals), n
    a, b = sorted(vals[:2])
    return f"{'log:' if form == 'log' else ''}{a:g}:{b:g}:{n}", n


@st.composite
def valid_sweep(draw):
    """(argv without outputs, {axis: points}, engine): a small sweep that should run."""
    engine = draw(st.sampled_from(["analytic"] * 4 + ["mujoco"]))
    durations = ["0.5", "1"] if engine == "mujoco" else ["0.5", "1", "2", "3"]
    args = ["sweep", "--duration", draw(st.sampled_from(durations)), "--no-progress"]
    if engine == "mujoco":
        args += ["--engine", "mujoco"]
    elif draw(st.integers(0, 4)) == 0:
        args += ["--output-dt", draw(st.sampled_from(["0.01", "0.02", "0.05"]))]
    for opt, values in (
        ("--step", ["0.5", "1", "2", "5"]),
        ("--c", ["1", "1.5", "2"]),
        ("--g-mu-max", ["0.5", "1", "2"]),
        ("--u-max", ["5", "10", "50"]),
    ):
        if draw(st.integers(0, 3)) == 0:
            args += [opt, draw(st.sampled_from(values))]
    ctrl = draw(st.sampled_from(sorted(CONTROLLERS)))
    fric = draw(st.sampled_from(sorted(FRICTIONS)))
    args += ["--controller", ctrl, "--friction", fric]
    params = dict(PLANT)
    params |= {f"controller.{k}": r for k, r in CONTROLLERS[ctrl].items()}
    params |= {f"friction.{k}": r for k, r in FRICTIONS[fric].items()}
    if draw(st.integers(0, 5)) == 0:
        args += ["--observer", "soft-coulomb:scale=0.8,K2=1"]
        params |= OBSERVER
    names = draw(st.lists(st.sampled_from(sorted(params)), min_size=1, max_size=2, unique=True))
    shape = {}
    for name in names:
        text, n = draw(axis_values(*params[name], most=min(3, 6 // math.prod(shape.values()))))
        args += ["--grid", f"{name}={text}"]
        shape[name] = n
    if draw(st.booleans()):
        args += ["--chunk-size", draw(st.sampled_from(["1", "2", "4", "256"]))]
    args += ["--workers", "1"]
    if draw(st.integers(0, 3)) == 0:
        args += ["--retries", draw(st.sampled_from(["0", "1"]))]
    return args, shape, engine


def _break(draw, args: list[str], what: str) -> list[str]:
    if what == "grid":
        i = args.index("--grid")
        return [*args[: i + 1], draw(st.sampled_from(BROKEN_GRIDS)), *args[i + 2 :]]
    if what == "twice":
        i = args.index("--grid")
        return [*args, "--grid", args[i + 1].split("=")[0] + "=7,8"]
    if what == "option":
        opt, value = draw(st.sampled_from([
            ("--duration", "-1"), ("--duration", "nan"), ("--duration", "0"), ("--c", "0.5"),
            ("--c", "inf"), ("--step", "nan"), ("--g-mu-max", "-1"), ("--u-max", "0"),
            ("--chunk-size", "0"), ("--chunk-size", "-1"), ("--workers", "0"),
            ("--workers", "-3"), ("--retries", "-1"), ("--connect-timeout", "nan"),
            ("--connect-timeout", "0"), ("--output-dt", "0"), ("--output-dt", "5"),
            ("--controller", "pd:G1=nan"), ("--friction", "coulomb:scale=-1"),
            ("--friction", "bogus"), ("--observer", "coulomb:K9=1"), ("--contact", "injected"),
        ]))  # fmt: skip
        return [*args, opt, value]
    if what == "scheduler":
        return [*args, "--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", "0.2"]
    if what == "native":
        return [*args, "--engine", "mujoco", "--contact", "native"]
    return args


@st.composite
def sweep_example(draw):
    """(argv without outputs, shape, engine, broken: what is broken or None, out kind,
    out suffix, plot kind or None, store: None/'dir'/'resume'/'file')."""
    broken = None if draw(st.integers(0, 9)) < 10 * SWEEP_VALID else draw(st.sampled_from(BREAKS))
    args, shape, engine = draw(valid_sweep())
    args = _break(draw, args, broken)
    out_kind = draw(st.sampled_from(PATH_KINDS[1:])) if broken == "out" else "ok"
    suffix = draw(st.sampled_from([".csv", ".nc", ".parquet", ".CSV"]))
    two = sum(n > 1 for n in shape.values()) == 2
    plot = None
    if broken == "plot":
        plot = draw(st.sampled_from(PATH_KINDS[1:]))
    elif broken == "one-axis-plot" or (two and draw(st.booleans())):
        plot = "ok"
    store = "file" if broken == "store-file" else draw(st.sampled_from([None, "dir", "resume"]))
    return args, shape, engine, broken, out_kind, suffix, plot, store


def check_sweep_files(argv, shape: dict[str, int], out: Path, plot: Path | None):
    """A finished sweep's files read back with the grid's axes and size."""
    from mjtraction.studies.sweep import load_results
    from mjtraction.studies.sweep.results import OUTCOMES

    ds = load_results(out)
    assert dict(ds.sizes) == shape, (argv, dict(ds.sizes))
    assert set(ds["outcome"].values.ravel()) <= set(OUTCOMES), (argv, ds["outcome"].values)
    if plot is not None:
        assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", (argv, "--plot is no PNG")
    return ds


@FUZZ
@given(example=sweep_example())
def test_sweep_never_tracebacks_or_hangs(example, tmp_path_factory, capsys):
    import numpy as np

    args, shape, engine, broken, out_kind, suffix, plot_kind, store = example
    hypothesis.event(f"sweep: {broken or 'valid'}")
    root = tmp_path_factory.mktemp("fuzz")
    (root / "o").mkdir()
    out = make_path(root / "o", out_kind, suffix)
    args = [*args, "--out", str(out)]
    outputs = [out]
    plot = None
    if plot_kind is not None:
        (root / "p").mkdir()
        plot = make_path(root / "p", plot_kind, ".png")
        args += ["--plot", str(plot)]
        outputs.append(plot)
    if store in ("dir", "resume"):
        args += ["--store", str(root / "store")]
    elif store == "file":
        (root / "storefile").write_text("")
        args += ["--store", str(root / "storefile")]
    before = _files(root)
    code, err = run(args, capsys)
    check(args, code, err, outputs, root, before)
    if code == 2:
        assert not (root / "store").exists(), (args, "bad input made a store")
    if broken is None and code != 0:
        hypothesis.event(f"valid sweep exit {code}")
    if code != 0:
        return
    hypothesis.event(f"ran {engine} sweep, {math.prod(shape.values())} cases")
    ds = check_sweep_files(args, shape, out, plot)
    if store in ("dir", "resume"):
        assert (root / "store" / "manifest.json").is_file(), (args, "no manifest in --store")
    if store == "resume":  # the same sweep again reuses every stored chunk, same results
        again = out.with_name("again" + suffix)
        argv2 = [a if a != str(out) else str(again) for a in args]
        argv2 = [a for a in argv2 if a != str(plot)]
        if plot is not None:
            argv2.remove("--plot")
        before = _files(root)
        code2, err2 = run(argv2, capsys)
        check(argv2, code2, err2, [again], root, before)
        assert code2 == 0, (argv2, err2)
        ds2 = check_sweep_files(argv2, shape, again, None)
        for k in ds.data_vars:
            a, b = ds[k].values, ds2[k].values
            nan = a.dtype.kind == "f"
            assert np.array_equal(a, b, equal_nan=nan), (argv2, k, a, b)


# ------------------------------------------------------------------ video
def _gl_works() -> bool:
    """Can this process render off-screen with EGL (a context, one frame)?"""
    if "mujoco" in sys.modules and os.environ.get("MUJOCO_GL") != "egl":
        return False
    try:
        from mjtraction.render import use_gl
        from mjtraction.render.gl import import_mujoco, make_renderer

        use_gl("egl")
        mujoco = import_mujoco()
        model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
        r = make_renderer(mujoco, model, 48, 64)
        r.close()
        return True
    except Exception:
        return False


@pytest.fixture(scope="module")
def rendering(request):
    """'egl' when videos render for real, else 'stub' (the renderer replaced, see above)."""
    return "egl" if _gl_works() else "stub"


@pytest.fixture
def maybe_stub(rendering, monkeypatch):
    if rendering == "stub":
        import mjtraction.render as render
        from mjtraction.files.atomic import atomic_path

        def fake(trajs, path, settings, *labels):
            with atomic_path(path) as tmp:
                tmp.write_bytes(b"stub video")

        monkeypatch.setattr(render, "use_gl", lambda backend=None: "egl")
        monkeypatch.setattr(render, "write_video", fake)
        monkeypatch.setattr(render, "write_comparison", fake)
    return rendering


COMPARE = st.sampled_from(
    [["controller=slip"], ["step=2"], ["bogus=1"], ["step"], ["step=nan"], ["duration=0.5"],
     ["engine=mujoco"], ["step=2", "step=3"], ["u-max=10", "controller=slip"], ["c=1"]]
)  # fmt: skip


@st.composite
def video_args(draw):
    args = ["video", *draw(case_args(mujoco=False))]
    args += ["--fps", draw(pick(["1", "2", "4"], ["0", "-1", "1000"]))]
    args += ["--width", draw(pick(["64", "32"], ["0", "-2", "3", "100000"]))]
    args += ["--height", draw(pick(["48", "32"], ["0", "47", "100000"]))]
    if draw(st.booleans()):
        args += ["--speed", draw(pick(["1", "4", "1e300"],
                                      ["0", "-1", "nan", "inf", "1e-300", "1e-6"]))]  # fmt: skip
    if draw(st.booleans()):
        args += ["--no-charts"]
    if draw(st.integers(0, 3)) == 0:
        args += ["--compare", *draw(COMPARE)]
    if draw(st.integers(0, 5)) == 0:
        args += ["--gl", draw(st.sampled_from(["egl", "osmesa"]))]
    return args


@FUZZ
@given(
    args=video_args(),
    out_kind=PATHS,
)
def test_video_never_tracebacks_or_hangs(args, out_kind, maybe_stub, tmp_path_factory, capsys):
    root = tmp_path_factory.mktemp("fuzz")
    out = make_path(root, out_kind, ".mp4")
    args = [*args, "--out", str(out)]
    before = _files(root)
    code, err = run(args, capsys)
    check(args, code, err, [out], root, before)
