"""How a MuJoCo cart's run ends early, and how it says so: MuJoCo's warnings that mean the
integration broke (a divergence), and a NaN or inf from a model or law (a failure).

Shared by the per-case cart (:mod:`.cart`, its Python and compiled loops) and the batched
engine (:mod:`.cart_batch`, which reads the same warning counters per lane).
"""

from __future__ import annotations

from typing import Any

import mujoco

from mjtraction.errors import Diverged, SimulationError

__all__ = ["BAD_WARNINGS", "divergence", "failure", "warned"]

BAD_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADCTRL,
    mujoco.mjtWarning.mjWARN_CNSTRFULL,
)
"""MuJoCo's warnings that end a run as diverged."""


def warned(warn: list[Any], k: int, every: int, dt: float) -> str | None:
    """Why the run diverged, from the warning counters ``warn`` (MjData.warning entries of
    :data:`BAD_WARNINGS`) read at step k, every ``every`` steps of dt [s]; None: none."""
    bad = [
        f"{mujoco.mjtWarning(int(w)).name} (x{st.number})"
        for w, st in zip(BAD_WARNINGS, warn, strict=True)
        if st.number > 0
    ]
    if not bad:
        return None
    since = max(0.0, (k - every) * dt)
    return f"MuJoCo warned (first after t = {since:.6g} s): " + ", ".join(bad)


def failure(why: str, k: int, dt: float) -> SimulationError:
    """A NaN or inf at step k of dt [s], naming the piece (``why``)."""
    return SimulationError(f"{why} at t = {k * dt:.6g} s (MuJoCo cart): the run failed")


def divergence(why: str, k: int, dt: float) -> Diverged:
    """A run that diverged at step k of dt [s] (``why``), with what may help."""
    t = k * dt
    return Diverged(
        f"MuJoCo simulation diverged (detected at t = {t:.6g} s): {why}. A smaller time step "
        f"(physics_dt = {dt:g} s now) or a softer friction model may help; see docs/mujoco.md "
        "for the stability limit",
        t,
    )
