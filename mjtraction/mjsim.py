"""The MuJoCo engine: the paper's cart (models/scene.xml) running a :class:`~mjtraction.sim.Case`.

Two ways to get traction (``contact``):

- ``"injected"`` (default): the drive-wheel contacts are frictionless (condim 1: normal force
  only) and the traction of ``case.friction`` is added in MuJoCo's passive-force callback,
  +m·a on the cart's slide joint and −r·m·a on the axle. The normal force is taken as m·g,
  the paper's assumption (section 3.1), not the contact solver's: the passive callback runs
  before this step's contact forces are solved (google-deepmind/mujoco #1223).
- ``"native"``: MuJoCo's own frictional contact with μ = g·μmax / g; ``case.friction`` is
  not used. :class:`NativeContact` holds the settings that make it as Coulomb-like as
  MuJoCo allows; docs/mujoco.md has what they give (traction limit, creep).

The controller and the observer run in Python in the step loop, at the physics rate or at a
slower ``control_dt`` with zero-order hold. The output is a :class:`~mjtraction.sim.Trajectory`
with the analytic engine's columns and units, sampled every physics step (``case.dt``).

Discrete-time details (each matters for agreement with the analytic engine):

- MuJoCo's Euler step is semi-implicit: v_{k+1} = v_k + dt·v̇(q_k, v_k), so the slip obeys
  v_s,k+1 = v_s,k + dt·(u_k − c·a_k) exactly, with a_k computed from the state at step k.
- ``needs_hold`` models (Coulomb, hysteresis) get the traction that keeps the slip constant,
  hold = u/c, and their stick term k·v_s is limited to the fastest stable discrete decay,
  k_eff = min(k, 1/(c·dt)): with k_eff = 1/(c·dt) one step zeroes the slip (deadbeat
  sticking), where the continuous k = 1e4 1/s would make Euler oscillate and grow.
- A dynamic model's state z advances once per physics step, after mj_step, with the slip
  velocity the callback saw (``advance``: exact for frozen slip). The callback itself is a
  pure function of (qvel, z, hold): extra mj_forward calls (rendering, RK4 stages) recompute
  the same force and change nothing. z is part of :meth:`CartSim.get_state`.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from . import assets
from .control import Controller, PDController, SlipController
from .friction import Coulomb, FrictionModel, FriedlandHysteresis, LuGre, SoftCoulomb
from .params import PhysicalParams, check_positive
from .plant import SimulationError
from .sim import Case, Trajectory

__all__ = [
    "CONTACTS",
    "C_ONE",
    "INTEGRATORS",
    "CartSim",
    "NativeContact",
    "build_model",
    "passive_callback",
    "physical_params",
    "simulate_mujoco",
]

CONTACTS = ("injected", "native")
INTEGRATORS = {
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
}
C_ONE = 1.0 + 1e-3
"""The c a case with c = 1 (J → ∞) is simulated with: J = 1000·m r². Eq. (17)'s slip rate
differs by 0.1%, and rolling acceleration u/c by 0.1% (docs/mujoco.md)."""

DEFAULT_M = 1.0  # [kg]
DEFAULT_R = 0.1  # [m]
DEFAULT_G = 9.81  # [m/s²]
AXLE_MASS_FRACTION = 0.1  # the drive axle and wheels' share of m
RUNAWAY = 1e8  # |x|, |v|, |v_s| beyond this is a diverged simulation
WARNINGS_EVERY = 256  # physics steps between checks of MuJoCo's warning counters
SETTLE_TIME = 0.3  # [s] the cart sinks into its soft contacts before t = 0

_BAD_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADCTRL,
    mujoco.mjtWarning.mjWARN_CNSTRFULL,
)


# --------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class NativeContact:
    """Contact settings of the native-friction mode (docs/mujoco.md says why each).

    condim: 3 (sliding friction in the contact plane; the sphere has one contact point)
    impratio: frictional-to-normal impedance ratio [-], > 0 (larger: stiffer friction)
    noslip_iterations: post-solver iterations that remove tangential creep [-], >= 0
    solref: (time constant [s], damping ratio [-]) of the contact; the time constant is
        raised to 2·dt when smaller (MuJoCo's own stability floor)
    solimp: (d0, dwidth, width [m], midpoint, power) impedance of the contact
    """

    condim: int = 3
    impratio: float = 100.0
    noslip_iterations: int = 0
    solref: tuple[float, float] = (0.01, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.99, 0.999, 0.001, 0.5, 2.0)

    def __post_init__(self) -> None:
        if self.condim not in (3, 4, 6):
            raise ValueError(f"condim must be 3, 4 or 6 for frictional contact, got {self.condim}")
        check_positive("impratio", self.impratio)
        if int(self.noslip_iterations) != self.noslip_iterations or self.noslip_iterations < 0:
            raise ValueError(
                f"noslip_iterations must be an integer >= 0, got {self.noslip_iterations}"
            )
        if len(self.solref) != 2 or len(self.solimp) != 5:
            raise ValueError("solref needs 2 numbers and solimp 5")
        check_positive("solref time constant", self.solref[0])
        check_positive("solref damping ratio", self.solref[1])
        d0, dw = self.solimp[0], self.solimp[1]
        if not (0 < d0 < 1 and 0 < dw < 1):
            raise ValueError(f"solimp d0 and dwidth must be in (0, 1), got {self.solimp[:2]}")


def physical_params(case: Case, physical: PhysicalParams | None = None) -> PhysicalParams:
    """The physical cart for ``case``: m = 1 kg, r = 0.1 m, g = 9.81 m/s² by default.

    J = m r²/(c − 1), with c = 1 (the paper's case study) simulated as :data:`C_ONE`;
    μ = g·μmax / g. A given ``physical`` must have the case's c (any c in (1, 1.01] for a
    case with c = 1) and g·μmax (relative 1e-9): the friction models' levels come from the
    case.
    """
    c, gmu = case.plant.c, case.plant.g_mu_max
    if physical is None:
        c_sim = C_ONE if c == 1.0 else c
        m, r, g = DEFAULT_M, DEFAULT_R, DEFAULT_G
        return PhysicalParams(m=m, J=m * r * r / (c_sim - 1.0), r=r, g=g, mu_max=gmu / g)
    if not isinstance(physical, PhysicalParams):
        raise ValueError(f"physical must be a PhysicalParams, got {physical!r}")
    if c == 1.0:
        if not physical.c <= 1.01:
            raise ValueError(
                f"the case has c = 1; a physical cart for it needs c = 1 + m r²/J <= 1.01, "
                f"got {physical.c:.6g}"
            )
    elif abs(physical.c - c) > 1e-9 * c:
        raise ValueError(f"physical c = {physical.c:.12g} does not match the case's c = {c:g}")
    if abs(physical.g_mu_max - gmu) > 1e-9 * gmu:
        raise ValueError(
            f"physical g·mu_max = {physical.g_mu_max:.12g} does not match the case's "
            f"g_mu_max = {gmu:g}"
        )
    return physical


def _check_physical(p: PhysicalParams) -> None:
    """Refuse carts MuJoCo would accept but simulate badly (PhysicalParams refuses the rest)."""
    if not isinstance(p, PhysicalParams):
        raise ValueError(f"physical must be a PhysicalParams, got {p!r}")
    for name, value, lo, hi in (
        ("m", p.m, 1e-3, 1e6),
        ("r", p.r, 1e-3, 10.0),
        ("g", p.g, 1e-2, 1e3),
    ):
        if not lo <= value <= hi:
            raise ValueError(
                f"{name} = {value:g} is outside the range the model supports [{lo:g}, {hi:g}]"
            )
    if not p.mu_max <= 10.0:
        raise ValueError(f"mu_max = {p.mu_max:g} is not a friction coefficient (allowed <= 10)")
    if not p.c <= 1e4:
        raise ValueError(f"c = 1 + m r²/J = {p.c:g} is too large (J too small); allowed c <= 1e4")


# --------------------------------------------------------------------------- model
def build_model(
    physical: PhysicalParams,
    contact: str = "injected",
    *,
    dt: float = 1e-3,
    integrator: str = "Euler",
    native: NativeContact | None = None,
) -> mujoco.MjModel:
    """Compile models/scene.xml with the cart's parameters set through mujoco.MjSpec.

    physical: the cart (m [kg], J [kg m²], r [m], g [m/s²], μ [-])
    contact: 'injected' (frictionless wheel contacts, condim 1) or 'native' (condim 3, μ)
    dt: physics time step [s]; integrator: 'Euler', 'implicitfast' or 'RK4'
    """
    _check_physical(physical)
    if contact not in CONTACTS:
        raise ValueError(f"contact must be one of {', '.join(CONTACTS)}, got {contact!r}")
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {', '.join(INTEGRATORS)}, got {integrator!r}")
    dt = check_positive("dt", dt)
    native = native or NativeContact()
    m, r, J = physical.m, physical.r, physical.J

    spec = mujoco.MjSpec.from_file(str(assets.scene_path()))
    opt = spec.option
    opt.timestep = dt
    opt.integrator = INTEGRATORS[integrator]
    opt.gravity = [0.0, 0.0, -physical.g]

    # Masses: the axle (with wheels) is a share of m; its inertia about the axle, a solid
    # sphere pair's 0.4 m_w r² or J/2 if that is smaller, plus armature (the motor rotor,
    # which the paper counts in J) make J exactly.
    m_w = AXLE_MASS_FRACTION * m
    i_w = min(0.4 * m_w * r * r, 0.5 * J)
    cart, axle = spec.body("cart"), spec.body("drive_axle")
    cart.mass = m - m_w
    axle.mass = m_w
    axle.inertia = [i_w, i_w, i_w]
    spec.joint("axle").armature = J - i_w

    # Geometry: wheel radius r sets the axle height; the idler is visual only.
    cart.pos = [0.0, 0.0, r]
    for side in ("left", "right"):
        wheel = spec.geom(f"wheel_{side}")
        wheel.size = [r, 0.0, 0.0]
        tyre = spec.geom(f"tyre_{side}")
        tyre.size = [r, tyre.size[1], 0.0]
        spoke = spec.geom(f"spoke_{side}")
        spoke.size = [0.85 * r, spoke.size[1], spoke.size[2]]
        if contact == "native":
            wheel.condim = native.condim
            wheel.friction = [physical.mu_max, 0.0, 0.0]
            wheel.solref = [max(native.solref[0], 2.0 * dt), native.solref[1]]
            wheel.solimp = list(native.solimp)
        else:
            wheel.condim = 1
            wheel.friction = [0.0, 0.0, 0.0]
    idler = spec.geom("idler")
    idler.size = [0.5 * r, 0.0, 0.0]
    idler.pos = [idler.pos[0], 0.0, -0.5 * r]
    if contact == "native":
        opt.impratio = native.impratio
        opt.noslip_iterations = int(native.noslip_iterations)
    else:
        opt.noslip_iterations = 0
    with _no_callback():  # compiling runs mj_forward: a Python callback there raises (#1376)
        return spec.compile()


# --------------------------------------------------------------------------- scalar kernels
# The core models broadcast over NumPy arrays; at one call per physics step that costs
# microseconds each. These closures are the same formulas in scalar math for the common
# models (tests/test_mujoco_kernels.py checks them against the core), and fall back to the
# core's own methods for the rest.
ForceFn = Callable[[float, Any, float, float], float]  # (v_s, z, v, hold) -> a [m/s²]
AdvanceFn = Callable[[float, Any, float], Any]  # (v_s, z, dt) -> z


def friction_kernel(model: FrictionModel) -> tuple[ForceFn, AdvanceFn | None, Any]:
    """(force, advance, z0) for ``model`` in scalar form; advance is None for static models."""
    L = model.level
    n = model.n_states
    if type(model) is SoftCoulomb:
        k = model.sharpness
        tanh = math.tanh
        return (lambda vs, z, v, hold: L * tanh(k * vs)), None, None
    if type(model) is Coulomb:
        eps, k, bs = model.eps, model.stick_rate, model.stiction * L

        def coulomb(vs: float, z: Any, v: float, hold: float) -> float:
            b = bs if abs(vs) < eps else L
            a = hold + k * vs
            return b if a > b else (-b if a < -b else a)

        return coulomb, None, None
    if type(model) is FriedlandHysteresis:
        K, eps, dec, half = model.K, model.eps, model.decay, 0.5 * L
        tanh, exp = math.tanh, math.exp

        def sg(x: float) -> float:
            return tanh(x / eps) if eps > 0 else (x > 0) - (x < 0)

        def friedland(vs: float, z: float, v: float, hold: float) -> float:
            return half * (sg(vs) + sg(K * z)) * exp(-dec * abs(vs))

        def friedland_advance(vs: float, z: float, dt: float) -> float:
            return z + (vs - K * z) * _phi(K, dt)

        return friedland, friedland_advance, 0.0
    if type(model) is LuGre:
        s0, s1, s2, st1, vst = (
            model.sigma0,
            model.sigma1,
            model.sigma2,
            model.stiction - 1.0,
            model.v_stribeck,
        )
        exp = math.exp

        def rate(vs: float) -> float:
            q = vs / vst
            return s0 * abs(vs) / (1.0 + st1 * exp(-q * q))

        last = [math.nan, 0.0]  # (v_s, rate) of the last force call: advance reuses it

        def lugre(vs: float, z: float, v: float, hold: float) -> float:
            q = vs / vst
            b = s0 * abs(vs) / (1.0 + st1 * exp(-q * q))  # rate(vs), inlined: one call less
            last[0] = vs
            last[1] = b
            return L * (s0 * z + s1 * (vs - b * z) + s2 * vs)

        def lugre_advance(vs: float, z: float, dt: float) -> float:
            b = last[1] if vs == last[0] else rate(vs)
            return z + (vs - b * z) * _phi(b, dt)

        return lugre, lugre_advance, 0.0

    # Generic: the core's vectorized methods on 0-d / (n_states,) arrays.
    if n == 0:
        return (lambda vs, z, v, hold: float(model.force(vs, v=v, hold=hold))), None, None

    def force(vs: float, z: Any, v: float, hold: float) -> float:
        return float(model.force(vs, z, v=v, hold=hold))

    def advance(vs: float, z: Any, dt: float) -> Any:
        return np.asarray(model.advance(vs, z, dt), dtype=float)

    return force, advance, model.z0()


def _phi(b: float, dt: float) -> float:
    """(1 − e^{−b dt})/b, the exact-step factor of ż = a − b z (dt as b → 0)."""
    bdt = b * dt
    return dt * (1.0 - 0.5 * bdt) if bdt < 1e-9 else -math.expm1(-bdt) / b


def stick_correction(model: FrictionModel, c: float, dt: float) -> float:
    """Δk [1/s] to add to hold·(per unit v_s) so a stick term k·v_s becomes k_eff·v_s.

    k_eff = min(k, 1/(c·dt)): the discrete slip update v_s ← v_s(1 − c·dt·k) is stable and
    monotone only for c·dt·k <= 1; k_eff = 1/(c dt) zeroes the slip in one step.
    """
    k = getattr(model, "stick_rate", None) if model.needs_hold else None
    if not k:
        return 0.0
    return min(k, 1.0 / (c * dt)) - k


def controller_kernel(ctrl: Controller, x_r: float) -> Callable[[float, float, float], float]:
    """u(x, v, v_s) [m/s²] in scalar form (eqs. 18, 22 with saturation)."""
    if type(ctrl) in (PDController, SlipController):
        g1, g2 = ctrl.G1, ctrl.G2
        g3 = ctrl.G3 if type(ctrl) is SlipController else 0.0
        um = ctrl.u_max
        if um is None:
            return lambda x, v, vs: g1 * (x_r - x) - g2 * v - g3 * vs

        def law(x: float, v: float, vs: float) -> float:
            u = g1 * (x_r - x) - g2 * v - g3 * vs
            return um if u > um else (-um if u < -um else u)

        return law
    return lambda x, v, vs: float(ctrl(x_r, x, v, vs))


# --------------------------------------------------------------------------- callback
@contextlib.contextmanager
def _no_callback() -> Iterator[None]:
    """No passive callback for the block (compiling, settling); the previous one after."""
    previous = mujoco.get_mjcb_passive()
    mujoco.set_mjcb_passive(None)
    try:
        yield
    finally:
        mujoco.set_mjcb_passive(previous)


@contextlib.contextmanager
def passive_callback(sim: CartSim) -> Iterator[None]:
    """Install ``sim``'s passive-force callback for the block; restore the previous one.

    The previous callback comes back even if the block raises. MuJoCo's callback is global,
    so the callback checks that it is called with ``sim``'s own model and data and raises
    otherwise: stepping another simulator inside the block fails loudly instead of applying
    one cart's friction to another.
    """
    previous = mujoco.get_mjcb_passive()
    mujoco.set_mjcb_passive(sim._passive)  # built in CartSim.__init__
    try:
        yield
    finally:
        mujoco.set_mjcb_passive(previous)


# --------------------------------------------------------------------------- simulator
class CartSim:
    """One MuJoCo cart running one case: model, data, friction/observer/control state.

    contact: 'injected' or 'native' (see the module docstring)
    control_dt: controller and observer period [s], a multiple of case.dt (None: case.dt)
    physical: the physical cart (default :func:`physical_params`)
    integrator: 'Euler' (default), 'implicitfast' or 'RK4'
    native: contact settings for 'native'
    """

    def __init__(
        self,
        case: Case,
        *,
        contact: str = "injected",
        control_dt: float | None = None,
        physical: PhysicalParams | None = None,
        integrator: str = "Euler",
        native: NativeContact | None = None,
    ) -> None:
        if not isinstance(case, Case):
            raise TypeError(f"case must be a Case, got {type(case).__name__}")
        if contact not in CONTACTS:
            raise ValueError(f"contact must be one of {', '.join(CONTACTS)}, got {contact!r}")
        self.case, self.contact = case, contact
        self.physical = physical_params(case, physical)
        dt = case.dt
        if control_dt is None:
            self.control_every = 1
        else:
            control_dt = check_positive("control_dt", control_dt)
            ratio = control_dt / dt
            if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * ratio:
                raise ValueError(
                    f"control_dt ({control_dt:g} s) must be a whole multiple of the physics "
                    f"time step dt ({dt:g} s)"
                )
            self.control_every = round(ratio)
        self.control_dt = self.control_every * dt
        self.model = build_model(
            self.physical, contact, dt=dt, integrator=integrator, native=native
        )
        self.data = mujoco.MjData(self.model)
        m = self.model
        # Python ints: indexing a NumPy array with NumPy integers is slower.
        self._ix = int(m.jnt_qposadr[m.joint("slide").id])
        self._iv = int(m.jnt_dofadr[m.joint("slide").id])
        self._iw = int(m.jnt_dofadr[m.joint("axle").id])
        self._act = int(m.actuator("drive").id)
        # The masses MuJoCo integrates with, read back from its mass matrix.
        with _no_callback():
            mujoco.mj_forward(m, self.data)
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, self.data, full)
        self.mass = float(full[self._iv, self._iv])  # m [kg]
        self.inertia = float(full[self._iw, self._iw])  # J [kg m²]
        if abs(full[self._iv, self._iw]) > 1e-12 * self.mass:
            raise SimulationError("slide and axle are inertially coupled: check models/cart.xml")
        self.r = self.physical.r
        self.c = 1.0 + self.mass * self.r**2 / self.inertia
        self.torque_per_u = self.inertia / self.r  # τ = J u / r
        self.normal = self.mass * self.physical.g  # m g [N], the paper's normal force

        # Friction (injected), controller and observer in scalar form.
        fr = case.friction
        self._force, self._advance, self._z0 = friction_kernel(fr)
        self._needs_hold = fr.needs_hold
        self._dk = stick_correction(fr, self.c, dt)
        self._law = controller_kernel(case.controller, case.x_r)
        self._uses_slip = case.controller.uses_slip
        obs = case.observer
        self._obs = obs
        if obs is not None:
            self._obs_force, _, _ = friction_kernel(obs.friction)
            self._obs_dk = stick_correction(obs.friction, obs.c + obs.K2, self.control_dt)
        self._passive = self._make_passive()
        self._settle()
        self.reset()

    # -- state ------------------------------------------------------------------------
    def _settle(self) -> None:
        """Let the cart sink into its soft contacts (no torque, no injected friction)."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        with _no_callback():
            for _ in range(max(1, round(SETTLE_TIME / m.opt.timestep))):
                mujoco.mj_step(m, d)
        self._qpos0 = d.qpos.copy()
        self._qpos0[self._ix] = 0.0
        self._qpos0[m.jnt_qposadr[m.joint("axle").id]] = 0.0

    def reset(self) -> None:
        """Back to t = 0: at rest on the floor, friction state z0, observer believes no slip."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:] = self._qpos0
        with _no_callback():
            mujoco.mj_forward(m, d)
        self.k = 0
        self.z = self._z0
        self.w = 0.0 if self._obs is None else float(self._obs.w0(0.0, 0.0))
        self.u = 0.0
        self.v_s_hat = math.nan
        self.hold = 0.0
        self.a = 0.0

    _PY_STATE = ("k", "z", "w", "u", "v_s_hat", "hold", "a")

    def get_state(self) -> tuple[np.ndarray, dict[str, Any]]:
        """A snapshot (MuJoCo's integration state + the Python-side state) for set_state."""
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        buf = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, buf, spec)
        py = {k: getattr(self, k) for k in self._PY_STATE}
        if isinstance(py["z"], np.ndarray):
            py["z"] = py["z"].copy()
        return buf, py

    def set_state(self, state: tuple[np.ndarray, dict[str, Any]]) -> None:
        """Restore a :meth:`get_state` snapshot; the run continues bit-identically."""
        buf, py = state
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        mujoco.mj_setState(self.model, self.data, buf, spec)
        for k, val in py.items():
            setattr(self, k, val.copy() if isinstance(val, np.ndarray) else val)
        with _no_callback():
            mujoco.mj_forward(self.model, self.data)

    # -- the passive callback -----------------------------------------------------------
    def _make_passive(self) -> Callable[[mujoco.MjModel, mujoco.MjData], None]:
        """The injected traction callback: +m a on the slide, −r m a on the axle.

        A closure over this simulator's model, data and constants (attribute lookups cost
        as much as the physics here); it reads the state, hold and z, writes only forces
        and ``self.a``, so calling it more than once per step changes nothing.
        """
        model, data, sim = self.model, self.data, self
        # memoryviews of MjData's buffers (valid for its life): indexing them gives Python
        # floats at a third of the cost of ndarray indexing.
        qvel, qfrc = memoryview(data.qvel), memoryview(data.qfrc_passive)
        iv, iw, r, mass = self._iv, self._iw, self.r, self.mass
        force, dk = self._force, (self._dk if self._needs_hold else 0.0)
        injected = self.contact == "injected"

        def passive(m: mujoco.MjModel, d: mujoco.MjData) -> None:
            if m is not model or d is not data:
                raise SimulationError(
                    "the injected-friction callback of one CartSim was called with another "
                    "model/data: two simulators are being stepped inside one callback context"
                )
            if not injected:
                return
            v = qvel[iv]
            vs = r * qvel[iw] - v
            a = force(vs, sim.z, v, sim.hold + dk * vs)
            sim.a = a
            f = mass * a
            qfrc[iv] += f
            qfrc[iw] -= r * f

        return passive

    # -- the step loop ----------------------------------------------------------------
    def run(self) -> Trajectory:
        """Simulate case.duration from the present state; sample every physics step.

        The trajectory's t restarts at 0 (times relative to this run's start); a run after
        :meth:`reset` is the case from rest. The control phase restarts with each run.
        """
        case = self.case
        n = len(case.t)
        m, d = self.model, self.data
        qpos, qvel = memoryview(d.qpos), memoryview(d.qvel)
        ctrl, qfrc_c = memoryview(d.ctrl), memoryview(d.qfrc_constraint)
        ix, iv, iw, iact = self._ix, self._iv, self._iw, self._act
        r, c, dt, every = self.r, self.c, m.opt.timestep, self.control_every
        law, uses_slip, obs = self._law, self._uses_slip, self._obs
        advance, tq = self._advance, self.torque_per_u
        injected = self.contact == "injected"
        inv_m = 1.0 / self.mass
        if obs is not None:
            K1, K2, cK2, dtc = obs.K1, obs.K2, obs.c + obs.K2, self.control_dt
            c_obs, of, odk = obs.c, self._obs_force, self._obs_dk
        warn = [d.warning[int(w)] for w in _BAD_WARNINGS]
        step = mujoco.mj_step
        # Logged to lists (appending a float is cheaper than storing into an ndarray).
        X: list[float] = []
        V: list[float] = []
        VS: list[float] = []
        U: list[float] = []
        F: list[float] = []
        VH: list[float] = []
        u, w, vh = self.u, self.w, self.v_s_hat
        phase = 0  # steps since the last control update, counted from this run's start
        k0 = self.k
        with passive_callback(self) if injected else contextlib.nullcontext():
            for i in range(n):
                x = qpos[ix]
                v = qvel[iv]
                vs = r * qvel[iw] - v
                if not (abs(x) < RUNAWAY and abs(v) < RUNAWAY and abs(vs) < RUNAWAY):
                    self._diverged(
                        k0 + i, f"state ran away or is not finite (x={x:g}, v={v:g}, v_s={vs:g})"
                    )
                if phase == 0:
                    if obs is not None:
                        vh = K1 * x + K2 * v + w
                        u = law(x, v, vh)
                        w += dtc * (-cK2 * of(vh, None, v, u / c_obs + odk * vh) - K1 * v + u)
                        self.w, self.v_s_hat = w, vh
                    else:
                        u = law(x, v, vs) if uses_slip else law(x, v, 0.0)
                    self.u = u
                    self.hold = u / c
                    ctrl[iact] = tq * u
                phase = phase + 1 if phase + 1 < every else 0
                step(m, d)
                if advance is not None:
                    self.z = advance(vs, self.z, dt)
                X.append(x)
                V.append(v)
                VS.append(vs)
                U.append(u)
                F.append(self.a if injected else qfrc_c[iv] * inv_m)
                VH.append(vh)
                if i % WARNINGS_EVERY == 0:
                    self._check_warnings(k0 + i + 1, warn)
            self.k = k0 + n
            self._check_warnings(self.k, warn)
        cols = np.array([X, V, VS, U, F])
        if not np.all(np.isfinite(cols)):
            self._diverged(self.k, "the trajectory has NaN or inf")
        return Trajectory(
            t=case.t,
            x=cols[0],
            v=cols[1],
            v_s=cols[2],
            u=cols[3],
            f=cols[4],
            v_s_hat=None if obs is None else np.array(VH),
            case=case,
            engine=f"mujoco-{self.contact}",
        )

    def _check_warnings(self, k: int, warn: list) -> None:
        bad = [
            f"{mujoco.mjtWarning(int(w)).name} (x{s.number})"
            for w, s in zip(_BAD_WARNINGS, warn, strict=True)
            if s.number > 0
        ]
        if bad:
            self._diverged(k, "MuJoCo warned: " + ", ".join(bad))

    def _diverged(self, k: int, why: str) -> None:
        t = k * self.model.opt.timestep
        raise SimulationError(
            f"MuJoCo simulation diverged (detected at t = {t:.6g} s): {why}. A smaller time step "
            f"(dt = {self.model.opt.timestep:g} s now) or a softer friction model may help; "
            "see docs/mujoco.md for the stability limit"
        )


def simulate_mujoco(
    case: Case,
    *,
    contact: str = "injected",
    control_dt: float | None = None,
    physical: PhysicalParams | None = None,
    integrator: str = "Euler",
    native: NativeContact | None = None,
) -> Trajectory:
    """Run ``case`` on the MuJoCo cart; case.dt is the physics time step [s].

    contact: 'injected' (case.friction through the passive callback) or 'native' (MuJoCo's
        contact friction, μ = g_mu_max / g; case.friction unused)
    control_dt: controller/observer period [s], a multiple of case.dt (zero-order hold)
    physical: the physical cart; default m = 1 kg, r = 0.1 m, g = 9.81, J from c
    integrator: MuJoCo integrator ('Euler' default; passive-callback forces are explicit
        in every integrator, google-deepmind/mujoco #2433). Under 'RK4' the friction state
        is frozen over the four stages and the logged f is the last stage's.
    native: contact settings for 'native' (default :class:`NativeContact`)

    Raises SimulationError on divergence (runaway or non-finite state, MuJoCo warnings).
    """
    sim = CartSim(
        case,
        contact=contact,
        control_dt=control_dt,
        physical=physical,
        integrator=integrator,
        native=native,
    )
    return sim.run()
