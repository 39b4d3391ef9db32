"""MuJoCo's OpenGL backend for off-screen rendering, chosen before mujoco is imported.

MuJoCo picks its GL backend from ``MUJOCO_GL`` once, when ``mujoco`` is first imported
(``mujoco/rendering/classic/gl_context.py`` reads it at import), and PyOpenGL fixes its
platform on its own first import too. So the variable must be set in the process before
anything imports mujoco: :func:`use_gl` does that, and refuses, with the reason, when mujoco
was already imported with another backend. ``egl`` is the default (it works without a
display, on a GPU or Mesa's llvmpipe); ``osmesa`` is the pure-software fallback.
"""

from __future__ import annotations

import os
import sys

__all__ = ["GL_BACKENDS", "INSTALL_HINT", "RenderError", "import_mujoco", "use_gl"]

GL_BACKENDS = ("egl", "osmesa", "glfw")
INSTALL_HINT = (
    "Off-screen rendering needs an OpenGL backend for MuJoCo, chosen with the environment "
    "variable MUJOCO_GL (or --gl): MUJOCO_GL=egl needs libEGL (Debian/Ubuntu: apt-get "
    "install libegl1 libgl1, and libegl-mesa0 for software rendering without a GPU); "
    "MUJOCO_GL=osmesa needs OSMesa (apt-get install libosmesa6). PyOpenGL must be installed "
    "(it comes with mujoco)."
)


class RenderError(RuntimeError):
    """No working OpenGL backend, or a video that cannot be written."""


def use_gl(backend: str | None = None) -> str:
    """Select MuJoCo's GL backend before mujoco is imported; return the one in force.

    backend: 'egl' or 'osmesa' ('glfw' needs a display); None keeps MUJOCO_GL if set,
    else 'egl'. Raises RenderError if the name is unknown or mujoco was already imported
    with a different MUJOCO_GL (it cannot switch backends afterwards).
    """
    current = os.environ.get("MUJOCO_GL", "").strip().lower()
    chosen = (backend or current or "egl").strip().lower()
    if chosen not in GL_BACKENDS:
        raise RenderError(
            f"MUJOCO_GL={chosen!r} is not a backend this tool can render with; allowed: "
            f"{', '.join(GL_BACKENDS)}. {INSTALL_HINT}"
        )
    if "mujoco" in sys.modules and current != chosen:
        raise RenderError(
            f"mujoco was imported with MUJOCO_GL={current or '(unset)'!s} before "
            f"{chosen!r} could be selected, and MuJoCo reads it only at import; set "
            f"MUJOCO_GL={chosen} in the environment before starting Python"
        )
    os.environ["MUJOCO_GL"] = chosen
    if chosen in ("egl", "osmesa"):
        # MuJoCo refuses a PYOPENGL_PLATFORM that differs from MUJOCO_GL (an inherited
        # 'egl' breaks --gl osmesa): make them agree.
        os.environ["PYOPENGL_PLATFORM"] = chosen
    return chosen


def import_mujoco():
    """``mujoco``, imported under the backend :func:`use_gl` keeps (RenderError if it fails)."""
    use_gl(None)
    try:
        import mujoco
    except Exception as e:  # e.g. an invalid MUJOCO_GL makes the import itself fail
        raise RenderError(
            f"cannot import mujoco with MUJOCO_GL={os.environ.get('MUJOCO_GL')}: "
            f"{type(e).__name__}: {e}. {INSTALL_HINT}"
        ) from e
    return mujoco


def make_renderer(mujoco, model, height: int, width: int, max_geom: int = 10_000):
    """A ``mujoco.Renderer``, or RenderError with installation hints.

    max_geom: the scene's capacity in geoms (each costs about 1 kB: mujoco's default of
    10,000 holds 9.6 MB).
    """
    try:
        return mujoco.Renderer(model, height, width, max_geom=max_geom)
    except Exception as e:
        raise RenderError(
            f"could not create an off-screen OpenGL context with "
            f"MUJOCO_GL={os.environ.get('MUJOCO_GL', '')}: {type(e).__name__}: {e}. "
            f"{INSTALL_HINT}"
        ) from e
