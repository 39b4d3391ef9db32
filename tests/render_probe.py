"""Run by tests/test_render.py in a subprocess (MuJoCo fixes its GL backend at import):
renders a few 3-D views in-process and prints what the test checks, as one JSON line.

- gate: the gate's foot projected by mjtraction.render.project, and the red pixels of the
  rendered stripe on that row (the projection is our formula, the pixels MuJoCo's);
- arrow: red pixels at the right and left edges for a gate 3 m ahead and 3 m behind;
- distance: orange (chassis) pixels at camera distances 0.6 m and 1.6 m;
- legend: the slip legend's gradient row, bottom left, and whether its pasted copy is
  exactly what drawing it on the frame gives.
"""

from __future__ import annotations

import json
import sys

import numpy as np

from mjtraction import Case, simulate
from mjtraction.render import VideoSettings, use_gl
from mjtraction.render.scene import CartScene

W, H = 320, 240


def red(img: np.ndarray) -> np.ndarray:
    img = img.astype(int)
    return (img[..., 0] > 170) & (img[..., 1] < 90) & (img[..., 2] < 90)


def orange(img: np.ndarray) -> np.ndarray:  # the chassis material, 0.85 0.35 0.1, lit
    img = img.astype(int)
    return (img[..., 0] > 150) & (img[..., 1] > 50) & (img[..., 1] < 150) & (img[..., 2] < 60)


def view(step: float, **settings) -> tuple[np.ndarray, CartScene]:
    traj = simulate(Case.from_specs(x_r=step, duration=1.0))
    with CartScene(traj, W, H, VideoSettings(**settings)) as scene:
        return scene.at(0.0), scene  # t = 0: at rest, v_s = 0, grey wheels


def main() -> None:
    use_gl(sys.argv[1] if len(sys.argv) > 1 else None)
    out: dict = {}
    img, scene = view(0.35, overlay=False)
    col, row, depth = scene.gate_pixel()
    r = round(row)
    cols = np.nonzero(red(img)[r])[0]
    out["gate"] = dict(col=col, row=row, depth=depth, red_cols=cols.tolist())
    ahead, _ = view(3.0)
    behind, _ = view(-3.0)
    mid = slice(int(0.3 * H), int(0.7 * H))
    out["arrow"] = dict(
        ahead_right=int(red(ahead)[mid, -8:].sum()),
        ahead_left=int(red(ahead)[mid, :8].sum()),
        behind_right=int(red(behind)[mid, -8:].sum()),
        behind_left=int(red(behind)[mid, :8].sum()),
        plain_edges=int(red(view(3.0, overlay=False)[0])[mid][:, [0, 1, 2, -3, -2, -1]].sum()),
    )
    near, _ = view(0.0, distance=0.6, overlay=False)
    far, _ = view(0.0, distance=1.6, overlay=False)
    out["distance"] = dict(near=int(orange(near).sum()), far=int(orange(far).sum()))
    legend, scene = view(0.0)
    band = legend[H - 12 : H - 4, : W // 2].astype(int)
    out["legend_red_pixels"] = int(red(band).sum())
    # the legend is drawn once and pasted: drawing it directly over the frame changes nothing
    from PIL import Image, ImageDraw

    from mjtraction.render.scene import _font

    img, size = Image.fromarray(legend), max(8, H // 26)
    scene._slip_legend(ImageDraw.Draw(img), _font(size), size)
    out["legend_paste_exact"] = bool(np.array_equal(np.asarray(img), legend))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
