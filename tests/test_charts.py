"""The videos' strip charts, without OpenGL: what each frame shows of the traces and the cursor.

matplotlib draws the traces (the full image); the per-frame composition only copies pixels
and places the cursor and dots from the axes' transforms. So the checks here hold the
composition against matplotlib's own drawing: the dot must sit on the line matplotlib drew,
the revealed part must be matplotlib's pixels, the cursor must move with time.
"""

from __future__ import annotations

import numpy as np
import pytest

from mjtraction import Case, simulate
from mjtraction.render import StripCharts, chart_limits
from mjtraction.render.charts import COLOURS, CURSOR

W, H = 384, 432


def _rgb(name: str) -> np.ndarray:
    return np.array([int(COLOURS[name][i : i + 2], 16) for i in (1, 3, 5)], dtype=float)


def _near(img: np.ndarray, name: str, tol: float = 40.0) -> np.ndarray:
    """Mask of pixels within tol (Euclidean, 0-255) of a trace colour."""
    return np.linalg.norm(img.astype(float) - _rgb(name), axis=-1) < tol


@pytest.fixture(scope="module")
def observed():
    case = Case.from_specs(
        controller="slip",
        u_max=10.0,
        x_r=5.0,
        duration=20.0,
        observer="soft-coulomb:scale=0.8,K2=1",
    )
    traj = simulate(case)
    return traj, StripCharts(traj, W, H)


def test_every_trace_is_drawn_and_only_up_to_the_cursor(observed):
    traj, ch = observed
    end = ch.at(float(traj.t[-1]))
    for name in ("x", "v_s", "v_s_hat", "u"):
        assert _near(end, name).sum() > 50, name  # each trace is there at the end
    t = 8.0
    img = ch.at(t)
    col = round(ch.column(t))
    legend = np.zeros((H, W), bool)  # legends are drawn whole, their samples in colour
    for q0, q1, p0, p1 in ch._legends:
        legend[q0:q1, p0:p1] = True
    a, b = col - 1 - ch.dot, col + 1 + ch.dot  # the cursor and the dots between
    for r0, r1, c0, c1 in ch._boxes:
        # Left of the cursor: matplotlib's pixels with the traces; right: the empty axes.
        keep = ~legend[r0:r1, c0:a]
        np.testing.assert_array_equal(img[r0:r1, c0:a][keep], ch.full[r0:r1, c0:a][keep])
        right, free = img[r0:r1, b:c1], ~legend[r0:r1, b:c1]
        assert not any(_near(right, n)[free].any() for n in ("x", "v_s", "u"))


def test_the_dot_sits_on_matplotlibs_line(observed):
    traj, ch = observed
    for t in (2.0, 6.0, 11.0, 17.0):
        col = round(ch.column(t))
        for panel, name, values in ch._traces:
            if name == "v_s_hat":
                continue  # dashed: the line may have a gap at this column
            r0, r1, *_ = ch._boxes[panel]
            rows = np.nonzero(_near(ch.full[r0:r1, col - 1 : col + 2], name).any(axis=1))[0] + r0
            assert rows.size, (t, name)
            y = float(np.interp(t, traj.t, values))
            # Within the drawn line's rows (1.2 pt wide, steep parts span more rows) ± 2 px.
            assert rows.min() - 2 <= ch.row(panel, y) <= rows.max() + 2, (t, name)
            # The dot is drawn there, unless the next trace's dot (v̂_s on v_s) covers it.
            later = [
                float(np.interp(t, traj.t, v)) for p, n, v in ch._traces if p == panel and n != name
            ]
            row = round(ch.row(panel, y))
            if all(abs(ch.row(panel, v) - row) > 2 * ch.dot + 1 for v in later):
                img = ch.at(t)
                assert _near(img[row, col - ch.dot : col + ch.dot + 1], name, 10).any()


def test_the_cursor_moves_with_time(observed):
    _traj, ch = observed
    r0, _r1, c0, c1 = ch._boxes[1]
    band = slice(r0 + 3, r0 + 12)  # a strip near the panel's top edge, clear of traces
    cols = []
    for t in (1.0, 5.0, 9.0, 13.0, 19.0):
        img = ch.at(t)
        dark = np.all(img[band, c0:c1] == CURSOR, axis=-1).all(axis=0)
        cols.append(float(np.mean(np.nonzero(dark)[0])) + c0)
    steps = np.diff(cols)
    assert np.all(steps > 0)
    # Equal time steps, equal pixel steps: the axis is linear in t (± 1 px rounding).
    np.testing.assert_allclose(steps[:3], steps[0], atol=1.0)
    # The axes span t0..t_end across their box: the cursor at t is at that fraction.
    for t, c in zip((1.0, 5.0, 9.0, 13.0, 19.0), cols, strict=True):
        assert abs(c - (c0 + (c1 - c0) * t / 20.0)) <= 2.0


def test_no_observer_no_estimate_and_shared_limits():
    a = simulate(Case.from_specs(controller="pd", x_r=3.5, duration=20.0))
    b = simulate(Case.from_specs(controller="slip", u_max=10.0, x_r=3.5, duration=10.0))
    ch = StripCharts(a, W, H)
    assert not _near(ch.full, "v_s_hat", 25).any()
    lim = chart_limits([a, b])
    assert lim.t == (0.0, 20.0)
    for key, lo_hi in lim.y.items():
        for tr in (a, b):
            values = {"x": tr.x, "v_s": tr.v_s, "u": tr.u}[key]
            assert lo_hi[0] < values.min() and values.max() < lo_hi[1]
    assert lim.y["u"][1] > 10.0  # the torque limit ±10 of b is in view
