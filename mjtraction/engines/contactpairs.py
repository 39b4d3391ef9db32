"""The wheel-floor contact pairs of the native-contact cart and their per-step friction
reference (issue 24; docs/mujoco.md, "Why a spinning wheel hopped").

The wheels collide with the floor through explicit ``<pair>``s (models/scene.xml): a pair has
``solreffriction``, the friction rows' own reference, which a geom does not, and
:func:`friction_schedule` caps that reference each step so that the convex solver does not
buy a spinning wheel's deceleration with normal force.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import mujoco

from mjtraction.params import check_positive

if TYPE_CHECKING:  # cartmodel imports this module
    from mjtraction.engines.cartmodel import NativeContact

__all__ = ["friction_schedule", "native_stepper", "set_pair", "wheel_pairs"]


def set_pair(pair: mujoco.MjsPair, wheel: mujoco.MjsGeom, native: NativeContact) -> None:
    """The wheel-floor pair (what collides) from the wheel geom's values (what build_model
    set: condim, μ, solref, solimp) plus the friction rows' solreffriction and the margin."""
    pair.condim = wheel.condim
    mu = float(wheel.friction[0])
    pair.friction = [mu, mu, 0.0, 0.0, 0.0]
    pair.solref = list(wheel.solref)
    pair.solimp = list(wheel.solimp)
    own = native.solreffriction != (0.0, 0.0)
    pair.solreffriction = list(native.solreffriction if own else pair.solref)
    pair.margin = float(native.margin)


def friction_schedule(
    model: mujoco.MjModel,
    native: NativeContact,
    level: float | Sequence[float],
    pairs: list[int] | None = None,
) -> Callable[..., None] | None:
    """The per-step friction reference of the wheel-floor pairs, or None (ceiling 0).

    level: the road's c·g·μ [m/s²]. The returned function, called with the slip
    v_s = r ω − v [m/s] and the drive u = r τ / J [m/s²] before each step, sets the pairs'
    friction time constant to max(T0, 2|v_s| / (d_width · β)), T0 the compiled one, with
    β = ceiling·level + max(0, −u·sign v_s): MuJoCo's friction reference is −b·v_s with
    b = 2 / (d_width · T), so this bounds it by β. Why: on the cone's boundary the convex
    solver meets part of that reference by raising the normal force (normal and friction
    residuals are one cost), μ b |v_s| per unit of tangential inertia; b = 200 1/s and v_s
    of metres per second launched the wheel (docs/mujoco.md, "Why a spinning wheel
    hopped"). β must exceed level − u·sign v_s for the friction to stay on the cone while a
    slipping wheel regrips (the slip then falls at the Coulomb rate): the ceiling (> 1)
    covers a drive along the slip, the second term a drive against it.

    pairs: the pair ids (default :func:`wheel_pairs`); ``schedule(v_s, u, i)`` with an index
    i sets pairs[i] alone (the four-wheel cart: one slip per wheel). level may then be one
    per pair [m/s²]: each contact's own Coulomb slip deceleration A_ii·μ_i·N_i (a light
    undriven wheel's is ten times a driven one's; one level for all starves it)."""
    ceiling = float(native.friction_ceiling)
    if ceiling == 0.0:
        return None
    pairs = wheel_pairs(model) if pairs is None else list(pairs)
    psr = model.pair_solreffriction
    t0 = float(psr[pairs[0], 0])
    two_over_dw = 2.0 / float(model.pair_solimp[pairs[0], 1])
    levels = [level] if isinstance(level, (int, float)) else list(level)
    if len(levels) not in (1, len(pairs)):
        raise ValueError(f"level needs 1 or {len(pairs)} values (one per pair), got {level!r}")
    bases = [ceiling * check_positive("level", float(lv)) for lv in levels]
    bases = bases * len(pairs) if len(bases) == 1 else bases

    def schedule(v_s: float, u: float, i: int | None = None) -> None:
        against = -u if v_s > 0.0 else u
        base = bases[0 if i is None else i]
        t = two_over_dw * abs(v_s) / (base + (against if against > 0.0 else 0.0))
        psr[pairs if i is None else pairs[i], 0] = t if t > t0 else t0

    return schedule


def wheel_pairs(model: mujoco.MjModel) -> list[int]:
    """The ids of the wheel-floor pairs (left, right): their ``pair_friction[:, :2]`` is the
    contact's μ (a road's profile writes it each step)."""
    return [int(model.pair(f"wheel_{side}_floor").id) for side in ("left", "right")]


def native_stepper(
    model: mujoco.MjModel,
    native: NativeContact,
    level: float,
    profile: Callable[[float], float] | None,
    mu: float,
) -> Callable[[float, float, float], None] | None:
    """What the one-axle cart does before each native step, or None (nothing to do):
    ``step(x, v_s, u)`` writes the road's μ·profile(x) to the wheel-floor pairs (and, as a
    mirror, the wheel geoms) when ``profile`` is given, and runs :func:`friction_schedule`.
    level: c·g·μ [m/s²]; mu: the road's top μ [-]; x [m], v_s [m/s], u [m/s²]."""
    schedule = friction_schedule(model, native, level)
    if schedule is None and profile is None:
        return None
    pairs = wheel_pairs(model)
    wheels = [int(model.geom(f"wheel_{side}").id) for side in ("left", "right")]
    pair_friction, geom_friction = model.pair_friction, model.geom_friction

    def step(x: float, v_s: float, u: float) -> None:
        if profile is not None:  # the wheels' μ from the road under them, this step
            mu_x = mu * profile(x)
            pair_friction[pairs, :2] = mu_x
            geom_friction[wheels, 0] = mu_x  # mirrored: the pairs collide
        if schedule is not None:
            schedule(v_s, u)

    return step
