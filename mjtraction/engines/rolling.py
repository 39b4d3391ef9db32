"""The batched MuJoCo engine's rolling tail: a lane's last stick phase without ``mj_step``.

A lane of law (18) that converges spends most of its run after its last slip, the wheel
rolling (Coulomb stick) while the rolling loop c ë + G2 ė + G1 e = 0 decays: in the
16 × 16 map of ``pd_step_map`` every converged lane (138 of 256) rolls from t = 2.0 s
(median) of its 60 s. Nothing happens there that the lane's outcome or metrics could
depend on and that MuJoCo computes and we cannot: for the contact-free injected cart the
step is a fixed linear recurrence. So the compiled loop (:mod:`.cart_batch_compiled`)
can run that phase with the recurrence in place of ``mj_step``, verifying at every step
that it still is that phase, and return to MuJoCo (from the exact state where it left, as
if it never tried) the moment it is not.

**The recurrence.** The contact-free cart (``wheel_contacts=False``) has q = (x, φ)
(slide, axle), nefc = 0, and a mass matrix diag(m, J): the slide and the hinge are
orthogonal and the axle's centre of mass lies on its hinge axis (:func:`eligible` reads M
back and refuses an off-diagonal term). On the paper's road gravity is −z, orthogonal to
both dofs, so MuJoCo's bias force is zero (up to its own rounding, a few 1e-17 N m on the
axle at some wheel angles: the only difference measured). The generalized forces are the
injected traction (m a, −r m a) in ``qfrc_applied`` and the drive τ (gear 1, gain 1;
:func:`~.cartmodel.check_model`) on the axle. MuJoCo's Euler step is then, in its own
order of operations (mj_fwdAcceleration: qfrc_smooth = passive − bias + applied +
actuator; mj_solveM with a diagonal LDL: qacc = qfrc_smooth · qLDiagInv; mj_Euler without
damping: qvel += qacc·dt; mj_integratePos: qpos += qvel·dt):

    v⁺ = v + (f · 1/m) dt,   ω⁺ = ω + ((−r f + τ) · 1/J) dt,   x⁺ = x + v⁺ dt,   f = m a,

with 1/m, 1/J MuJoCo's stored qLDiagInv. The loop evaluates the law, the observer and the
friction with their kernels exactly as in a MuJoCo step; only ``mj_step`` is replaced.
Measured over 20,000 random steps: x equal bit for bit, ω within 1.1e-19 rad/s on 26
steps (the bias rounding) — tests/test_rolling.py compares whole runs with and without
the tail.

**The phase.** Coulomb friction sticks while |v_s| < eps and the demand hold + Δk v_s +
k v_s lies strictly inside ±stiction·level (the kernel's clip inactive), and the law is
free (|u| < u_max, τ inside the motor's ctrlrange). The loop tries the recurrence at its
output samples (every second of simulated time, and not before the step where an earlier
try left stick) when the lane is free and |v_s| < eps; the try keeps the lane's MuJoCo
state untouched and snapshots its running metrics. If every remaining step of the run
stays in the phase, the run ends there: its samples and metrics are the recurrence's, and
``BatchResult.rolling_from`` holds the time [s] from which they were. Otherwise the
snapshot is restored and MuJoCo steps on from the try's start.

Where it applies (:func:`eligible`): the contact-free cart, the Euler integrator (implicit
fast factors M − dt·∂f/∂v in another order), Coulomb friction by capability
(:func:`sticks_like_coulomb`: Coulomb's kernel on Coulomb's parameters, so a subclass that
keeps them qualifies), and the compiled loop's cases. Elsewhere MuJoCo steps the whole run.
``simulate_batch(..., "mujoco", rolling_tail=False)`` turns it off.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from mjtraction.engines.cartmodel import has_contacts
from mjtraction.friction import Coulomb

__all__ = ["eligible", "sticks_like_coulomb"]


def sticks_like_coulomb(friction: Any) -> bool:
    """Whether ``friction``'s traction is Coulomb's kernel on Coulomb's parameters: what the
    tail's stick test reads (the kernel, and level, stiction, eps, stick_rate as the first
    four parameters). A capability test, not a type test: a subclass of Coulomb (or any
    model) that keeps the kernel and its parameters qualifies; one that overrides force()
    or changes the kernel does not."""
    return (
        friction.force_kernel is Coulomb.force_kernel
        and friction.defined_by_kernels()
        and tuple(friction.kernel_fields[:4]) == Coulomb.kernel_fields
        and friction.n_states == 0
    )


def eligible(cart: Any, loop: Any) -> tuple[float, float] | None:
    """(1/m, 1/J), MuJoCo's qLDiagInv of the slide and the axle, where the rolling tail
    applies to ``cart`` (a template :class:`~.cart.Cart`) with ``loop``'s friction; None
    where it does not (see the module doc)."""
    m = cart.model
    if has_contacts(m) or m.nv != 2 or m.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:
        return None
    if not sticks_like_coulomb(loop.friction) or np.any(np.asarray(m.opt.gravity)[:2] != 0.0):
        return None
    d = mujoco.MjData(m)
    d.qpos[:] = cart.home
    mujoco.mj_forward(m, d)
    full = np.zeros((2, 2))
    mujoco.mj_fullM(m, d, full)
    if full[0, 1] != 0.0 or np.any(d.qfrc_bias != 0.0) or np.any(d.qfrc_passive != 0.0):
        return None
    inv = d.qLDiagInv
    return float(inv[cart._iv]), float(inv[cart._iw])
