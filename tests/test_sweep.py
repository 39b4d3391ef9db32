"""Sweep machinery: grid, parameters, metrics, executors (Dask too), retries, resume, files."""

import logging
from concurrent.futures import Executor, ThreadPoolExecutor

import numpy as np
import pytest

from mjtraction import Case, simulate
from mjtraction.analysis.describing import outcome
from mjtraction.studies.sweep import (
    Grid,
    SerialExecutor,
    SweepError,
    apply_params,
    compare_boundaries,
    critical_boundary,
    load_results,
    metrics_arrays,
    observer_scale_map,
    pd_step_map,
    plot_stability_map,
    run_chunk,
    save_results,
    sweep,
)

REAL_RUN_CHUNK = run_chunk  # the tests below patch the module's name

BASE = Case.from_specs(friction="coulomb", controller="pd", duration=30.0)
# Law (18) with Coulomb friction: the critical step is ~2.5-3 m at G2 = 1 and ~5.5-6 m at
# G2 = 3, so these steps sit clearly on either side of it (no borderline case).
GRID = Grid.of({"controller.G2": [1.0, 3.0], "x_r": [1.0, 4.5, 8.0]})
WANT = [["converged", "diverged", "diverged"], ["converged", "converged", "diverged"]]


@pytest.fixture(scope="module")
def serial():
    return sweep(BASE, GRID, executor=SerialExecutor(), chunk_size=2, progress=False)


# --------------------------------------------------------------------------- grid and params
def test_grid_parse_forms():
    g = Grid.parse(["x_r=1:3:3", "controller.G2=log:0.1:10:3", "observer.scale=0.5,1.5"])
    assert g.names == ("x_r", "controller.G2", "observer.scale")
    assert g.shape == (3, 3, 2) and g.size == 18
    np.testing.assert_allclose(g.axes[0][1], [1, 2, 3])
    np.testing.assert_allclose(g.axes[1][1], [0.1, 1, 10])
    assert g.params(17) == {"x_r": 3.0, "controller.G2": 10.0, "observer.scale": 1.5}


@pytest.mark.parametrize(
    "text, match",
    [
        ("x_r", "NAME=VALUES"),
        ("x_r=1:2", "not a:b:n"),
        ("x_r=1:2:zero", "x_r.*not an integer"),
        ("controller.G2=a,b", "controller.G2.*not a number"),
        ("x_r=log:-1:2:3", "x_r.*log spacing"),
        ("x_r=1,1", "x_r.*repeats"),
    ],
)
def test_grid_parse_errors_name_the_parameter(text, match):
    with pytest.raises(ValueError, match=match):
        Grid.parse([text])


def test_apply_params_sets_every_part():
    base = Case.from_specs(
        friction="soft-coulomb:sharpness=50",
        controller="slip",
        observer="soft-coulomb:scale=0.8",
        g_mu_max=2.0,
    )
    k = apply_params(
        base,
        {
            "x_r": 3.0,
            "controller.G3": 10.0,
            "friction.scale": 0.5,
            "observer.scale": 1.2,
            "observer.K2": 2.0,
            "plant.c": 1.5,
            "friction.sharpness": 20.0,
            "controller.u_max": 4.0,
        },
    )
    assert k.x_r == 3.0 and k.controller.G3 == 10.0 and k.controller.u_max == 4.0
    assert k.friction.level == pytest.approx(1.0) and k.friction.sharpness == 20.0
    assert k.observer.friction.level == pytest.approx(2.4) and k.observer.K2 == 2.0
    assert k.plant.c == 1.5 and k.observer.c == 1.5  # the observer follows the plant's c
    # g_mu_max rescales both levels, keeping their scales
    k = apply_params(base, {"plant.g_mu_max": 4.0})
    assert k.friction.level == pytest.approx(4.0) and k.observer.friction.level == pytest.approx(
        3.2
    )


@pytest.mark.parametrize(
    "params, match",
    [
        ({"controller.G9": 1.0}, "controller.G9.*allowed: G1, G2"),
        ({"plant.c": 0.5}, r"plant.c.*must be in \[1"),
        ({"observer.K2": 1.0}, "no observer"),
        ({"duration": 5.0}, "duration.*fixed"),
        ({"wheel.r": 1.0}, "wheel.r.*part one of"),
        ({"friction.scale": -1.0}, "friction.scale.*> 0"),
    ],
)
def test_apply_params_errors_name_the_parameter(params, match):
    with pytest.raises(ValueError, match=match):
        apply_params(BASE, params)


def test_unknown_engine_option_is_refused_before_running():
    with pytest.raises(ValueError, match="max_stp"):
        sweep(BASE, GRID, executor=SerialExecutor(), progress=False, max_stp=0.1)


# --------------------------------------------------------------------------- metrics
def test_metrics_against_second_order_closed_form():
    # x = x_r (1 − e^{−ζωt}(cos ω_d t + ζ/√(1−ζ²) sin ω_d t)): overshoot e^{−πζ/√(1−ζ²)}.
    zeta, w = 0.3, 2.0
    wd = w * np.sqrt(1 - zeta**2)
    t = np.linspace(0.0, 30.0, 300001)
    x_r = np.array([2.0, -3.0])
    shape = 1 - np.exp(-zeta * w * t) * (
        np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * t)
    )
    x = x_r[:, None] * shape
    m = metrics_arrays(t, x, v_s=0.1 * x, u=2 * x, x_r=x_r)
    np.testing.assert_allclose(
        m["overshoot"], np.exp(-np.pi * zeta / np.sqrt(1 - zeta**2)), rtol=1e-6
    )
    # settling: the last time the envelope-bounded error leaves the 2 % band (brute force)
    outside = np.abs(shape - 1) > 0.02
    t_settle = t[np.nonzero(outside)[0][-1] + 1]
    np.testing.assert_allclose(m["settling_time"], t_settle, atol=1e-12)
    np.testing.assert_allclose(m["peak_slip"], 0.1 * np.abs(x).max(axis=1))
    np.testing.assert_allclose(m["peak_u"], 2 * np.abs(x).max(axis=1))
    np.testing.assert_allclose(m["final_error"], np.abs(x[:, -1] - x_r))
    assert list(m["outcome"]) == ["converged", "converged"]


def test_metrics_of_runaway_lane_are_nan():
    t = np.linspace(0, 1, 11)
    x = np.vstack([np.ones(11), np.r_[np.ones(5), np.full(6, np.nan)]])
    m = metrics_arrays(t, x, x, x, np.array([1.0, 1.0]))
    assert list(m["outcome"]) == ["converged", "diverged"]
    assert m["settling_time"][0] == 0.0
    assert all(np.isnan(m[k][1]) for k in ("settling_time", "peak_slip", "final_error"))


# --------------------------------------------------------------------------- sweep results
def test_sweep_matches_per_case_engine(serial):
    # The batched sweep and a loop of per-case LSODA runs agree case by case.
    ref = sweep(BASE, GRID, engine="analytic-per-case", executor=SerialExecutor(), progress=False)
    assert ref["outcome"].values.tolist() == WANT
    assert serial["outcome"].values.tolist() == WANT
    conv = serial["outcome"].values == "converged"
    # ROS2 at 10 ms vs LSODA: see test_batch (≤ 2 % of the step on trajectories)
    for k, tol in (("overshoot", 0.02), ("peak_u", 0.02 * 8)):
        np.testing.assert_allclose(serial[k].values[conv], ref[k].values[conv], atol=tol)
    # one case by hand through the public per-case API
    case = apply_params(BASE, GRID.params(4))
    assert outcome(simulate(case)) == serial["outcome"].values.ravel()[4]


def test_process_pool_equals_serial(serial):
    ds = sweep(BASE, GRID, workers=2, chunk_size=3, progress=False)
    np.testing.assert_array_equal(ds["outcome"].values, serial["outcome"].values)
    np.testing.assert_array_equal(ds["peak_u"].values, serial["peak_u"].values)


@pytest.mark.slow
def test_dask_local_cluster(serial):
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        by_client = sweep(BASE, GRID, scheduler=client, chunk_size=2, progress=False)
        by_address = sweep(
            BASE, GRID, scheduler=cluster.scheduler_address, chunk_size=3, progress=False
        )
    for ds in (by_client, by_address):
        np.testing.assert_array_equal(ds["outcome"].values, serial["outcome"].values)
        np.testing.assert_array_equal(ds["peak_u"].values, serial["peak_u"].values)


class FlakyExecutor(Executor):
    """Runs tasks serially; chunk ``bad`` raises on its first ``n_fail`` submissions."""

    def __init__(self, bad: int, n_fail: int):
        self.inner, self.bad, self.n_fail, self.calls = SerialExecutor(), bad, n_fail, []

    def submit(self, fn, /, *args, **kwargs):
        chunk = args[0]
        self.calls.append(chunk.index)
        if chunk.index == self.bad and self.calls.count(self.bad) <= self.n_fail:

            def boom():
                raise RuntimeError("worker lost")

            return self.inner.submit(boom)
        return self.inner.submit(fn, *args, **kwargs)


def test_failing_chunk_is_reported_and_retried(serial, caplog):
    ex = FlakyExecutor(bad=1, n_fail=1)
    with caplog.at_level(logging.WARNING, logger="mjtraction.studies.sweep"):
        ds = sweep(BASE, GRID, executor=ex, chunk_size=2, retries=2, progress=False)
    assert ex.calls.count(1) == 2 and ds.attrs["chunk_retries"] == 1
    msg = caplog.text
    assert "chunk 1 failed" in msg and "cases 2..3" in msg and "worker lost" in msg
    assert "'x_r': 8.0" in msg  # the failing chunk's cases are named
    np.testing.assert_array_equal(ds["outcome"].values, serial["outcome"].values)


def test_interrupted_sweep_resumes_from_store(serial, tmp_path):
    store = tmp_path / "chunks"
    with pytest.raises(SweepError) as info:
        sweep(
            BASE,
            GRID,
            executor=FlakyExecutor(bad=2, n_fail=99),
            chunk_size=2,
            retries=1,
            store=store,
            progress=False,
        )
    (failed,) = info.value.failed
    assert failed["chunk"] == 2 and failed["cases"] == [4, 5] and failed["attempts"] == 2
    assert failed["params"][0] == {"controller.G2": 3.0, "x_r": 4.5}
    assert sorted(p.name for p in store.glob("chunk-*.npz")) == [
        "chunk-00000.npz",
        "chunk-00001.npz",
    ]
    ex = FlakyExecutor(bad=-1, n_fail=0)
    ds = sweep(BASE, GRID, executor=ex, chunk_size=2, store=store, progress=False)
    assert ex.calls == [2] and ds.attrs["chunks_resumed"] == 2  # only the missing chunk ran
    np.testing.assert_array_equal(ds["outcome"].values, serial["outcome"].values)
    np.testing.assert_array_equal(ds["peak_u"].values, serial["peak_u"].values)
    with pytest.raises(ValueError, match="different sweep"):
        sweep(BASE, GRID, executor=ex, chunk_size=3, store=store, progress=False)


@pytest.mark.slow
def test_thread_pool_executor_works(serial):
    with ThreadPoolExecutor(2) as ex:
        ds = sweep(BASE, GRID, executor=ex, chunk_size=1, progress=False)
    np.testing.assert_array_equal(ds["overshoot"].values, serial["overshoot"].values)


# --------------------------------------------------------------------------- files and maps
@pytest.mark.parametrize("suffix", [".nc", ".parquet", ".csv"])
def test_save_load_round_trip(serial, tmp_path, suffix):
    if suffix == ".parquet":
        pytest.importorskip("pyarrow")
    path = save_results(serial, tmp_path / f"map{suffix}")
    back = load_results(path)
    np.testing.assert_array_equal(back["outcome"].values, serial["outcome"].values)
    for k in ("settling_time", "overshoot", "peak_slip", "peak_u", "final_error"):
        np.testing.assert_allclose(back[k].values, serial[k].values, rtol=1e-15, equal_nan=True)
    assert [p.name for p in tmp_path.iterdir()] == [f"map{suffix}"]  # no temp file left


def test_save_refuses_bad_outcome_and_writes_nothing(serial, tmp_path):
    bad = serial.copy(deep=True)
    bad["outcome"][0, 0] = ""
    with pytest.raises(ValueError, match="outcomes"):
        save_results(bad, tmp_path / "map.nc")
    with pytest.raises(ValueError, match=r"\.nc, \.parquet or \.csv"):
        save_results(serial, tmp_path / "map.xlsx")
    assert list(tmp_path.iterdir()) == []


def test_critical_boundary_brackets(serial):
    b = critical_boundary(serial, along="x_r")
    np.testing.assert_array_equal(b["lower"].values, [1.0, 4.5])
    np.testing.assert_array_equal(b["upper"].values, [4.5, 8.0])
    with pytest.raises(ValueError, match="not an axis"):
        critical_boundary(serial, along="G1")


def test_plot_stability_map_uses_given_axes(serial):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    assert plot_stability_map(serial, x="x_r", y="controller.G2", ax=ax) is fig
    assert ax.get_xlabel() == "x_r" and ax.get_ylabel() == "controller.G2"
    plt.close(fig)
    fig = plot_stability_map(serial, x="controller.G2", y="x_r")  # transposed grid
    mesh = fig.axes[0].collections[0]
    assert mesh.get_array().shape == (3, 2)  # rows are y = x_r
    plt.close(fig)
    with pytest.raises(ValueError, match="two axes"):
        plot_stability_map(serial.isel({"controller.G2": 0}))


@pytest.mark.slow
def test_mujoco_sweep_batched_equals_per_case():
    # Both MuJoCo engines on the grid: the same outcomes as the analytic engine (the steps
    # are far from the boundary), and batched = single-cart callback path to rounding.
    base = BASE.replace(dt=0.002)
    ds = sweep(base, GRID, engine="mujoco", executor=SerialExecutor(), progress=False)
    ref = sweep(base, GRID, engine="mujoco-per-case", executor=SerialExecutor(), progress=False)
    assert ds["outcome"].values.tolist() == WANT
    assert ref["outcome"].values.tolist() == WANT
    for k in ("settling_time", "overshoot", "peak_slip", "peak_u", "final_error"):
        np.testing.assert_allclose(
            ds[k].values, ref[k].values, rtol=1e-9, atol=1e-9, equal_nan=True
        )


@pytest.mark.slow
def test_paper_maps_show_the_papers_findings():
    # Law (18): a small step converges, a large one does not (Figures 5 and 6).
    pd = pd_step_map(
        steps=[1.0, 5.0], G2=[1.414], duration=40.0, executor=SerialExecutor(), progress=False
    )
    assert pd["outcome"].values.tolist() == [["converged", "diverged"]]
    # Observer (section 3.3): underestimated friction is safe at step 50, a 3x overestimate
    # is not; both converge at a small step.
    obs = observer_scale_map(
        steps=[2.0, 50.0],
        scales=[0.5, 3.0],
        duration=60.0,
        executor=SerialExecutor(),
        progress=False,
    )
    assert obs["outcome"].values.tolist() == [["converged", "converged"], ["converged", "diverged"]]


def test_compare_boundaries(serial):
    same = compare_boundaries(serial, serial)
    assert same["overlap"].all() and np.all(same["difference"].values == 0)
    other = serial.copy(deep=True)
    other["outcome"][1, 1] = "diverged"  # G2 = 3 now fails at 4.5 instead of 8
    cmp = compare_boundaries(serial, other)
    assert cmp["overlap"].values.tolist() == [True, False]
    np.testing.assert_allclose(cmp["difference"].values, [0.0, -3.5])


CRASH_FLAG = None  # set by the test; fork-started workers inherit it


def _crash_once(chunk, engine, options, window, tol):
    """run_chunk, except that chunk 1's first attempt kills its worker process."""
    import os
    from pathlib import Path

    flag = Path(CRASH_FLAG)
    if chunk.index == 1 and not flag.exists():
        flag.touch()
        os._exit(1)  # the worker dies: the pool breaks under every pending chunk
    return REAL_RUN_CHUNK(chunk, engine, options, window, tol)


def test_worker_crash_breaks_pool_and_chunks_are_retried(serial, tmp_path, monkeypatch):
    import mjtraction.studies.sweep.run as sweep_run

    monkeypatch.setattr(sweep_run, "run_chunk", _crash_once)
    monkeypatch.setitem(globals(), "CRASH_FLAG", str(tmp_path / "f"))
    ds = sweep(BASE, GRID, workers=2, chunk_size=2, progress=False)
    assert (tmp_path / "f").exists() and ds.attrs["chunk_retries"] >= 1
    np.testing.assert_array_equal(ds["outcome"].values, serial["outcome"].values)


def test_plot_stability_map_draws_a_hand_built_outcome_table():
    # The reproduction's observer map: a plain (scale × step) table with the true level
    # dashed, as mjtraction.render.plots.plot_outcome_map draws it.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import xarray as xr

    steps, scales = [2.0, 10.0, 50.0], [0.5, 1.0, 2.0]
    table = [["converged"] * 3, ["converged"] * 3, ["converged", "converged", "diverged"]]
    ds = xr.Dataset(
        {"outcome": (("observer.scale", "x_r"), table)},
        coords={"observer.scale": scales, "x_r": steps},
    )
    fig = plot_stability_map(
        ds,
        x="x_r",
        y="observer.scale",
        log=("x_r",),
        reference={"observer.scale": 1.0},
        reference_label="true level",
        labels={"x_r": "step command x_r [m]"},
    )
    ax = fig.axes[0]
    dashed = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
    assert len(dashed) == 1 and list(dashed[0].get_ydata()) == [1.0, 1.0]
    boundary = next(ln for ln in ax.lines if ln.get_linestyle() == "-")
    # the boundary along x_r: 30 m (between 10 and 50) at scale 2, none (inf: not drawn) below
    np.testing.assert_array_equal(boundary.get_xdata(), [np.nan, np.nan, 30.0])
    assert ax.get_xscale() == "log" and ax.get_xlabel() == "step command x_r [m]"
    assert "true level" in [t.get_text() for t in ax.get_legend().get_texts()]
    plt.close(fig)
    fig = plot_stability_map(ds["outcome"], x="x_r", y="observer.scale")  # a DataArray
    plt.close(fig)
    bad = ds.copy(deep=True)
    bad["outcome"][0, 0] = "exploded"
    with pytest.raises(ValueError, match="exploded"):
        plot_stability_map(bad)
    with pytest.raises(ValueError, match=r"reference 'controller\.G2'"):
        plot_stability_map(ds, reference={"controller.G2": 1.0})


def test_grid_values_probe_and_size_cap():
    g = Grid.of({"a.x": [3.0, 1.0, 2.0], "x_r": np.arange(40.0)})
    # values() rows are the flat cases in C order, as params() names them
    rows = g.values(37, 45)
    assert rows.shape == (8, 2)
    for i, row in zip(range(37, 45), rows, strict=True):
        assert dict(zip(g.names, row, strict=True)) == g.params(i)
    probes = g.probe_params()
    # every value of the short axis, the extremes of the long one, 1 + 2 + 15 sets in all
    assert {p["a.x"] for p in probes} == {1.0, 2.0, 3.0}
    assert {0.0, 39.0} <= {p["x_r"] for p in probes} and len(probes) == 18
    with pytest.raises(ValueError, match="1,001,000 cases is more than the 1,000,000"):
        Grid.of({"x_r": np.arange(1001.0), "controller.G2": np.arange(1000.0)})
    with pytest.raises(ValueError, match=r"x_r.*more than"):
        Grid.parse(["x_r=1:2:1000000000"])


def _bad_input_in_chunk_1(chunk, engine, options, window, tol):
    if chunk.index == 1:
        raise ValueError("a value the engine refuses")
    return REAL_RUN_CHUNK(chunk, engine, options, window, tol)


def test_bad_input_in_a_chunk_is_not_retried(monkeypatch):
    import mjtraction.studies.sweep.run as sweep_run

    monkeypatch.setattr(sweep_run, "run_chunk", _bad_input_in_chunk_1)
    ex = FlakyExecutor(bad=-1, n_fail=0)
    with pytest.raises(SweepError) as info:
        sweep(BASE, GRID, executor=ex, chunk_size=2, retries=2, progress=False)
    (failed,) = info.value.failed
    assert failed["chunk"] == 1 and failed["attempts"] == 1 and ex.calls == [0, 1, 2]


def test_grid_parameters_on_ones_own_observer():
    # An observer of one's own (no friction model of its own): sweeping its fields, and the
    # plant's, used to raise AttributeError ('... has no attribute friction'); its fields
    # are set, plant.g_mu_max rescales the plant's friction only, and observer.scale (a
    # friction level it does not have) is refused by name.
    from own_models import LinearSlipObserver

    from mjtraction import SlipController
    from mjtraction.studies.sweep import apply_params

    base = Case(observer=LinearSlipObserver(), controller=SlipController())
    assert apply_params(base, {"observer.k": 5.0}).observer.k == 5.0
    case = apply_params(base, {"plant.g_mu_max": 2.0})
    assert case.friction.level == 2.0 and case.observer == base.observer
    assert apply_params(base, {"plant.c": 3.0}).observer.c == 3.0
    with pytest.raises(ValueError, match=r"'observer.scale'.*allowed: k, K2, c$"):
        apply_params(base, {"observer.scale": 0.5})
