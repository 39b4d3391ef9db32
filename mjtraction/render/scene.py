"""The 3-D view: the MuJoCo cart replayed from a Trajectory, with the command gate.

Any trajectory plays, from either engine: the cart's slide joint is x(t) and the drive
axle's angle is ∫ ω dt with ω = (v + v_s)/r, so the wheel turns faster than the cart rolls
exactly when it slips (its spoke turns against the floor's checker). What a viewer sees:

- the MJCF's ``track`` camera, which follows the cart's centre of mass; ``trackcom``
  cameras sit at ``cam_poscom0`` from the subtree's centre of mass (``mj_camlight``), so a
  distance other than the MJCF's scales that offset (and ``cam_pos``, ``cam_pos0``);
- the commanded position x_r as a red gate on the floor (scene user geoms, added to the
  ``mjvScene`` after ``update_scene``, so the model itself is not changed), and, while the
  gate is out of the picture, an arrow at the frame's edge on its side with its distance;
- slip: the wheels go from the tyre's grey (rolling) to red (|v_s| >= ``slip_full``), with
  a legend of that scale, and a text line with t, x and v_s.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from mjtraction.case import Trajectory
from mjtraction.render.gl import import_mujoco, make_renderer
from mjtraction.render.settings import VideoSettings, qpos_track

__all__ = ["CartScene", "project"]

GATE_RGBA = np.array([0.9, 0.1, 0.1, 1.0])  # the command gate on the floor
GATE_RGB = (230, 26, 26)


def _scene_model(traj: Trajectory):
    """(model, data at its rest pose, r [m]): the MJCF cart MuJoCo simulates for this case
    (engines.cart.Cart's model in injected mode: contact-free, the wheels on the floor).

    Built with cartmodel.build_model as Cart builds it, without the engine around it: the
    view needs no closed loop, and importing the engine (numba and its compiled loop) adds
    61 MB to a process that has mujoco (measured with /proc/self/status VmRSS)."""
    import mujoco  # a model needs no GL: CartScene chose the backend (import_mujoco)

    from mjtraction.engines.cartmodel import build_model, physical_params

    case = traj.case
    physical = physical_params(case)
    model = build_model(physical, "injected", u_max=case.controller.u_max, grade=case.road.grade)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data, physical.r


@lru_cache(maxsize=16)
def _font(size: int):
    from PIL import ImageFont

    return ImageFont.load_default(size=size)


def project(
    point: NDArray, cam_pos: NDArray, cam_mat: NDArray, fovy_deg: float, width: int, height: int
) -> tuple[float, float, float]:
    """(column, row, depth [m]) of a world point in a MuJoCo camera's image.

    The camera looks along its frame's -z with y up (cam_mat: its 3 × 3 rotation, columns
    the frame's axes in world coordinates); fovy is the vertical field of view [deg], so the
    focal length is f = (height/2) / tan(fovy/2) pixels, column = width/2 + f x_c / depth and
    row = height/2 − f y_c / depth with depth = −z_c. Behind the camera depth <= 0.
    """
    pc = np.asarray(cam_mat).reshape(3, 3).T @ (np.asarray(point, float) - np.asarray(cam_pos))
    depth = -pc[2]
    f = 0.5 * height / np.tan(np.radians(fovy_deg) / 2)
    if depth <= 1e-9:
        return (np.inf if pc[0] >= 0 else -np.inf), 0.5 * height, float(depth)
    return 0.5 * width + f * pc[0] / depth, 0.5 * height - f * pc[1] / depth, float(depth)


class CartScene:
    """The 3-D view of ``traj``'s cart, ``width`` × ``height`` px; :meth:`at` renders time t.

    Needs a GL backend (:func:`mjtraction.render.use_gl` before mujoco is imported); raises
    RenderError with installation hints when no context can be made. Close it when done.
    """

    def __init__(
        self, traj: Trajectory, width: int, height: int, settings: VideoSettings, label: str = ""
    ) -> None:
        mujoco = self._mj = import_mujoco()
        model, data, r = _scene_model(traj)
        self.model, self.data, self.traj = model, data, traj
        self.width, self.height, self.settings, self.label = width, height, settings, label
        # Software GL (llvmpipe) is the common case here: shadows, reflections and 4× MSAA
        # would cost 10× per frame (0.19 s vs 0.02 s at 640 × 360 on one core).
        model.vis.quality.offsamples = 0
        # Memory (llvmpipe keeps GL buffers in main memory): shadows are never drawn (at()
        # turns them off), so no shadow map (MuJoCo allocates none at shadowsize 0; the
        # default 4096² depth-stencil texture is 64 MB), and an off-screen buffer of the
        # view's size, not the MJCF's 1280 × 720. Same pixels (tests/test_video_lean.py).
        model.vis.quality.shadowsize = 0
        model.vis.global_.offwidth, model.vis.global_.offheight = width, height
        self.cam = model.camera("track").id
        if settings.distance is not None:  # along the line of sight, about the com
            k = settings.distance / np.linalg.norm(model.cam_poscom0[self.cam])
            for arr in (model.cam_pos, model.cam_pos0, model.cam_poscom0):
                arr[self.cam] *= k
        # Room for the model's geoms and 1,000 more (the gate and ruler add under 30), not
        # mujoco's 10,000 geoms (9.6 MB); _add_boxes stops at the capacity.
        self.renderer = make_renderer(mujoco, model, height, width, max_geom=model.ngeom + 1000)
        self._ix = model.jnt_qposadr[model.joint("slide").id]
        self._ia = model.jnt_qposadr[model.joint("axle").id]
        self._qpos0 = data.qpos.copy()
        self._wheels = [
            model.geom(n).id
            for n in ("wheel_left", "wheel_right", "tyre_left", "tyre_right")
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) >= 0
        ]
        # here: importing render must not load mujoco
        from mjtraction.engines.cartmodel import SLIP_RED, rest_rgba, slip_rgba

        self._grey = rest_rgba(model, self._wheels)  # blend from the materials' colours
        self._slip_rgba, self._slip_red = slip_rgba, SLIP_RED
        tyre = model.geom("tyre_right")
        self._tyre_rgb = tuple(int(255 * c) for c in model.mat_rgba[tyre.matid[0]][:3])
        x, theta = qpos_track(traj, r)
        self._x, self._theta = x, theta

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> CartScene:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def pose(self, t: float) -> tuple[float, float, float]:
        """(x [m], axle angle [rad], v_s [m/s]) at time t [s], interpolated."""
        tr = self.traj
        return (
            float(np.interp(t, tr.t, self._x)),
            float(np.interp(t, tr.t, self._theta)),
            float(np.interp(t, tr.t, tr.v_s)),
        )

    def gate_pixel(self) -> tuple[float, float, float]:
        """(column, row, depth) of the gate's foot (x_r, 0, 0) in the last frame rendered."""
        d, m = self.data, self.model
        return project(
            np.array([self.traj.case.x_r, 0.0, 0.0]),
            d.cam_xpos[self.cam],
            d.cam_xmat[self.cam],
            float(m.cam_fovy[self.cam]),
            self.width,
            self.height,
        )

    def at(self, t: float) -> NDArray:
        """The view at time t [s], (height, width, 3) uint8."""
        mujoco, model, data = self._mj, self.model, self.data
        xk, th, vs = self.pose(t)
        data.qpos[:] = self._qpos0
        data.qpos[self._ix], data.qpos[self._ia] = xk, th
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        model.geom_rgba[self._wheels] = self._slip_rgba(self._grey, vs, self.settings.slip_full)
        self.renderer.update_scene(data, camera=self.cam)
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        _add_goal(mujoco, self.renderer.scene, self.traj.case.x_r)
        _add_ruler(mujoco, self.renderer.scene, xk)
        frame = self.renderer.render()
        if self.settings.overlay:
            frame = self._decorate(frame, t, xk, vs)
        return frame

    def _decorate(self, frame: NDArray, t: float, x: float, vs: float) -> NDArray:
        from PIL import Image, ImageDraw

        img = Image.fromarray(frame)
        draw = ImageDraw.Draw(img)
        h = self.height
        size = max(8, h // 26)
        font = _font(size)
        pad = max(2, size // 4)
        lines = [self.label] if self.label else []
        lines.append(f"t = {t:5.2f} s   x = {x:7.3f} m   v_s = {vs:+.3f} m/s")
        y: float = pad
        for text in lines:
            box = draw.textbbox((pad, y), text, font=font)
            draw.rectangle((box[0] - pad, box[1] - pad, box[2] + pad, box[3] + pad), fill=(0, 0, 0))
            draw.text((pad, y), text, fill=(255, 255, 255), font=font)
            y = box[3] + 2 * pad
        self._gate_arrow(draw, font, size, x)
        out = np.array(img)
        rows, cols, mask, block = self._legend(font, size)
        out[rows, cols][mask] = block[mask]
        return out

    def _legend(self, font, size: int) -> tuple:
        """The slip legend, drawn once (it is the same in every frame) on a canvas of a
        colour no drawing uses, then pasted where the drawing touched it: the pixels
        :meth:`_slip_legend` would draw on the frame, as everything it draws lies on its own
        opaque black box (tests/test_render.py compares them)."""
        if getattr(self, "_legend_cache", None) is None:
            from PIL import Image, ImageDraw

            blank = (1, 2, 3)
            img = Image.new("RGB", (self.width, self.height), blank)
            self._slip_legend(ImageDraw.Draw(img), font, size)
            drawn = np.any(np.asarray(img) != blank, axis=2)
            r, c = np.flatnonzero(drawn.any(axis=1)), np.flatnonzero(drawn.any(axis=0))
            rows, cols = slice(r[0], r[-1] + 1), slice(c[0], c[-1] + 1)
            self._legend_cache = (rows, cols, drawn[rows, cols], np.asarray(img)[rows, cols])
        return self._legend_cache

    def _gate_arrow(self, draw, font, size: int, x: float) -> None:
        """An arrow at the frame's edge towards the gate when it is out of the picture."""
        col, row, _ = self.gate_pixel()
        w, h = self.width, self.height
        if 0 <= col < w:
            return
        gap = self.traj.case.x_r - x
        right = col >= w
        s = max(6, size)
        yc = float(np.clip(row, 0.3 * h, 0.7 * h))
        tip = w - 2 if right else 1
        base = tip - s if right else tip + s
        draw.polygon([(tip, yc), (base, yc - 0.7 * s), (base, yc + 0.7 * s)], fill=GATE_RGB)
        text = f"x_r {abs(gap):.1f} m {'ahead' if gap > 0 else 'behind'}"
        tw = draw.textlength(text, font=font)
        tx = base - 3 - tw if right else base + 3
        ty = yc - size / 2 - 1
        box = draw.textbbox((tx, ty), text, font=font)
        draw.rectangle((box[0] - 2, box[1] - 2, box[2] + 2, box[3] + 2), fill=(0, 0, 0))
        draw.text((tx, ty), text, fill=GATE_RGB, font=font)

    def _slip_legend(self, draw, font, size: int) -> None:
        """Bottom left: the wheel colour scale, the tyre's grey at v_s = 0 to red."""
        h = self.height
        pad = max(2, size // 4)
        label, top = "wheel |v_s|  0", f">= {self.settings.slip_full:g} m/s"
        bar = max(12, self.width // 6)
        y0 = h - size - 3 * pad
        lw = draw.textlength(label, font=font)
        tw = draw.textlength(top, font=font)
        draw.rectangle((0, y0 - pad, lw + bar + tw + 5 * pad, h), fill=(0, 0, 0))
        draw.text((pad, y0), label, fill=(255, 255, 255), font=font)
        x0 = int(pad + lw + pad)
        lo, hi = np.array(self._tyre_rgb, float), 255 * self._slip_red[:3]
        for i in range(bar):
            c = tuple(int(v) for v in lo + (hi - lo) * i / max(1, bar - 1))
            draw.line((x0 + i, y0 + 1, x0 + i, y0 + size), fill=c)
        draw.text((x0 + bar + pad, y0), top, fill=(255, 255, 255), font=font)


def _add_boxes(mujoco, scene, boxes, rgba) -> None:
    """Boxes (half sizes [m], centre [m]) as scene user geoms, as many as the scene holds."""
    eye = np.eye(3).ravel()
    rgba = np.asarray(rgba, dtype=np.float32)
    for size, pos in boxes:
        if scene.ngeom >= scene.maxgeom:
            return
        mujoco.mjv_initGeom(
            scene.geoms[scene.ngeom],
            mujoco.mjtGeom.mjGEOM_BOX,
            np.array(size, dtype=float),
            np.array(pos, dtype=float),
            eye,
            rgba,
        )
        scene.ngeom += 1


def _add_goal(mujoco, scene, x_r: float) -> None:
    """The commanded position: a red stripe across the floor and a post."""
    boxes = [([0.025, 0.4, 0.002], [x_r, 0.0, 0.002]), ([0.01, 0.01, 0.25], [x_r, 0.42, 0.25])]
    _add_boxes(mujoco, scene, boxes, GATE_RGBA)


RULER_Y = -0.22  # [m]: on the floor just in front of the near wheel (its contact at y = -0.12)


def _add_ruler(mujoco, scene, x: float, reach: float = 1.2) -> None:
    """Tick marks on the floor every 0.1 m (longer every 0.5 m) within ``reach`` of x [m].

    The floor's checker has 1 m squares, too coarse to see the ground pass under a wheel
    0.2 m across; against the ticks, a rolling wheel's spoke turns as the ticks pass (the
    rim moves at r ω = v + v_s) and a slipping one turns faster or slower.
    """
    first, last = np.ceil((x - reach) * 10), np.floor((x + reach) * 10)
    ticks = np.arange(first, last + 1)
    boxes = [
        ([0.004, 0.06 if k % 5 == 0 else 0.03, 0.001], [k / 10, RULER_Y, 0.001]) for k in ticks
    ]
    _add_boxes(mujoco, scene, boxes, (0.92, 0.92, 0.92, 1.0))
