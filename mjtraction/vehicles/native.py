"""The four-wheel cart's native contact: each wheel-floor pair's friction reference capped
per step at that wheel's own Coulomb slip deceleration (issue 24; docs/mujoco.md, "The
four-wheel cart"; :func:`mjtraction.engines.contactpairs.friction_schedule`)."""

from __future__ import annotations

import math
from collections.abc import Callable

import mujoco
import numpy as np

from mjtraction.engines.cartmodel import NativeContact
from mjtraction.engines.contactpairs import friction_schedule
from mjtraction.vehicles.params import WHEELS, Cart4Params
from mjtraction.vehicles.wheels import WheelSet

__all__ = ["contact_inertia", "native_schedule"]


def contact_inertia(model: mujoco.MjModel, data: mujoco.MjData, ws: WheelSet) -> np.ndarray:
    """A_ii [1/kg]: each contact point's longitudinal inverse inertia at the present pose,
    the diagonal of G M⁻¹ Gᵀ (:mod:`.wheels`; mj_forward must have run)."""
    ws.slips(data, np.zeros(4))
    G = ws.jacobians(data).copy()
    X = np.zeros_like(G)
    mujoco.mj_solveM(model, data, X, G)
    return np.einsum("ij,ij->i", G, X)


def native_schedule(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    ws: WheelSet,
    p: Cart4Params,
    mu: float,
    split: tuple[float, float] | None,
    native: NativeContact | None,
) -> Callable[[], None] | None:
    """``step()``, to call before each mj_step, or None (friction_ceiling 0).

    Each wheel's level is its Coulomb slip deceleration A_ii·μ_i·N_i,max [m/s²]: A_ii at the
    settled pose, μ_i = mu times its side's ``split`` scale, N_i,max the corner's static load
    plus the largest transfer the road allows, m g μ_top h / L, over two wheels. step() reads
    each wheel's contact-point slip and the torque on its hinge (motor, and the brake's
    frictionloss against its rotation) as u_i = τ_i r / (I_w + armature)."""
    scales = [1.0] * 4 if split is None else [split[0 if w[1] == "l" else 1] for w in WHEELS]
    top = mu * max(scales)
    a_ii = contact_inertia(model, data, ws)
    levels = []
    for i, w in enumerate(WHEELS):
        static = p.static_front if w[0] == "f" else p.static_rear
        n_max = 0.5 * (static + p.mass * p.g * top * p.cg_height / p.wheelbase)
        levels.append(float(a_ii[i]) * mu * scales[i] * n_max)
    pairs = [int(model.pair(f"contact_{w}_floor").id) for w in WHEELS]
    schedule = friction_schedule(model, native or NativeContact(), levels, pairs)
    if schedule is None:
        return None
    spin = ws.spin_dofs
    per_torque = [p.radius / (float(model.dof_armature[dof]) + p.wheel_inertia) for dof in spin]
    brake = [float(model.dof_frictionloss[dof]) for dof in spin]
    slip = np.zeros(4)

    def step() -> None:
        ws.slips(data, slip)
        for i, dof in enumerate(spin):
            w = float(data.qvel[dof])
            tau = float(data.qfrc_actuator[dof]) - (math.copysign(brake[i], w) if w else 0.0)
            schedule(float(slip[i]), tau * per_torque[i], i)

    return step
