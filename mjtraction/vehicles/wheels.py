"""Per-wheel quantities of the four-wheel cart read from MuJoCo: slip, normal force, and the
traction that would hold each wheel's slip (the stick force), from MuJoCo's own dynamics.

**Slip.** Wheel i's contact point is its centre minus r ẑ (a sphere on the plane). The
velocity of the wheel's material point there is v_c = v_o + ω × (−r ẑ) (v_o, ω: the wheel
body's linear and angular velocity in the world, :func:`mujoco.mj_objectVelocity`), and the
slip velocity is v_s,i = −e·v_c, e the chassis' forward axis projected on the ground: for a
wheel rolling straight it is r ω_spin − v as in the paper (rim faster than the ground > 0).

**Traction.** A longitudinal traction F_i [N] acts on the wheel at that point along e; its
generalized force is g_iᵀ F_i with g_i = eᵀ J_p,i (J_p,i the point's translational Jacobian,
:func:`mujoco.mj_jac`).

**Stick force from MuJoCo's dynamics** (``needs_hold`` friction models). With G the rows g_i,
the slip accelerations are v̇_s = −G q̈ (the term J̇ q̇, the contact point's centripetal
acceleration, has no component along e for a wheel turning about its axle and is neglected),
and q̈ = M⁻¹ (b + Gᵀ F) with b = qfrc_passive (the suspension springs and dampers) +
the actuators' torques − qfrc_bias (gravity, Coriolis) + the previous step's constraint
force (normal contacts, brake: this step's is not solved yet). Hence

    v̇_s = −G M⁻¹ b − A F,   A = G M⁻¹ Gᵀ  (symmetric positive definite, [1/kg]).

The force that holds wheel i (v̇_s,i = 0) with the others' forces given is
hold_i = −((G M⁻¹ b)_i + Σ_{j≠i} A_ij F_j) / A_ii; the friction model then limits it
(Coulomb: clip to ± the level), and sweeping the wheels until nothing changes is projected
Gauss-Seidel, which converges for SPD A (the discrete friction problem of the four wheels).
In the friction model's units (traction per unit mass at the paper's normal force m g) the
hold is g·hold_i/N_i, and the wheel's inertia ratio, the paper's c, is c_i = A_ii N_i / g
(for the paper's cart A = 1/m + r²/J and N = m g give c = 1 + m r²/J): the discrete stick
correction k_eff = min(k, 1/(c_i dt)) uses it (mjtraction.closedloop's deadbeat sticking).
Implicit suspension damping (Euler's implicit joint damping) is not in M here; the stick
correction removes the slip that this leaves within a step.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from mjtraction.vehicles.params import WHEELS

__all__ = ["WheelSet"]


class WheelSet:
    """Indices and scratch buffers for the four wheels of one compiled cart4 model."""

    def __init__(self, model: mujoco.MjModel, radius: float) -> None:
        m = model
        self.model, self.r = m, float(radius)
        self.bodies = [int(m.body(f"wheel_{w}").id) for w in WHEELS]
        self.geoms = [int(m.geom(f"contact_{w}").id) for w in WHEELS]
        self.spin_dofs = [int(m.jnt_dofadr[m.joint(f"spin_{w}").id]) for w in WHEELS]
        self.chassis = int(m.body("chassis").id)
        self._geom_index = {g: i for i, g in enumerate(self.geoms)}
        self._vel = np.zeros(6)
        self._f6 = np.zeros(6)
        self._jacp = np.zeros((3, m.nv))
        self.G = np.zeros((4, m.nv))
        self.points = np.zeros((4, 3))
        self.e = np.array([1.0, 0.0, 0.0])

    def heading(self, d: mujoco.MjData) -> np.ndarray:
        """e: the chassis' forward axis projected on the ground, unit length."""
        xmat = d.xmat[self.chassis]
        ex, ey = float(xmat[0]), float(xmat[3])
        n = math.hypot(ex, ey)
        e = self.e
        e[0], e[1], e[2] = ex / n, ey / n, 0.0
        return e

    def slips(self, d: mujoco.MjData, out: np.ndarray) -> np.ndarray:
        """Each wheel's slip velocity v_s,i [m/s] (module doc), and the contact points."""
        m, r, vel = self.model, self.r, self._vel
        e = self.heading(d)
        for i, b in enumerate(self.bodies):
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, vel, 0)
            wx, wy, vx, vy = vel[0], vel[1], vel[3], vel[4]
            # v_c = v_o + ω × (−r ẑ) = (vx − r wy, vy + r wx, ·)
            out[i] = -(e[0] * (vx - r * wy) + e[1] * (vy + r * wx))
            p = self.points[i]
            p[:] = d.xpos[b]
            p[2] -= r
        return out

    def jacobians(self, d: mujoco.MjData) -> np.ndarray:
        """G (4, nv): row i maps q̇ to e·v_c,i (call :meth:`slips` first for the points)."""
        e, jacp = self.e, self._jacp
        for i, b in enumerate(self.bodies):
            mujoco.mj_jac(self.model, d, jacp, None, self.points[i], b)
            self.G[i] = e[0] * jacp[0] + e[1] * jacp[1]
        return self.G

    def normal_forces(self, d: mujoco.MjData, out: np.ndarray) -> np.ndarray:
        """Each wheel's contact normal force [N] of the last constraint solve (0 airborne)."""
        out[:] = 0.0
        f6, index = self._f6, self._geom_index
        for k in range(d.ncon):
            con = d.contact[k]
            i = index.get(int(con.geom[0]), index.get(int(con.geom[1])))
            if i is None or con.efc_address < 0:
                continue
            mujoco.mj_contactForce(self.model, d, k, f6)
            out[i] += f6[0]
        return out

    def tractions(self, d: mujoco.MjData, out: np.ndarray) -> np.ndarray:
        """Each wheel's longitudinal contact force along e [N] of the last solve (native)."""
        out[:] = 0.0
        f6, index, e = self._f6, self._geom_index, self.heading(d)
        for k in range(d.ncon):
            con = d.contact[k]
            g0, g1 = int(con.geom[0]), int(con.geom[1])
            i = index.get(g1, index.get(g0))
            if i is None or con.efc_address < 0:
                continue
            mujoco.mj_contactForce(self.model, d, k, f6)
            frame = con.frame
            world = f6[0] * frame[0:3] + f6[1] * frame[3:6] + f6[2] * frame[6:9]
            sign = 1.0 if g1 in index else -1.0  # the force is geom1's on geom2
            out[i] += sign * (e[0] * world[0] + e[1] * world[1])
        return out


def stick_solve(A, rhs, F, force_of, sweeps: int = 50, tol: float = 1e-12) -> None:
    """Projected Gauss-Seidel for the wheels' tractions F (in place; module doc).

    A: (4, 4) G M⁻¹ Gᵀ [1/kg]; rhs: G M⁻¹ b [m/s²]; force_of(i, hold_i) -> F_i [N], the
    friction model's traction of wheel i given the force that would hold it.
    """
    n = len(F)
    for _ in range(sweeps):
        change = 0.0
        for i in range(n):
            s = rhs[i]
            for j in range(n):
                if j != i:
                    s += A[i, j] * F[j]
            new = force_of(i, -s / A[i, i])
            change = max(change, abs(new - F[i]))
            F[i] = new
        if change <= tol * (1.0 + max(abs(x) for x in F)):
            return
