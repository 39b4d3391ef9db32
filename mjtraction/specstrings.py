"""SPEC strings, ``name`` or ``name:key=value,key=value``: how the CLI and sweeps name models.

Friction names are those of :data:`mjtraction.friction.FRICTION_MODELS`; every friction SPEC
also takes ``scale``, which multiplies the plant's g·μmax to give the model's level. A
published road surface (:data:`mjtraction.friction.SURFACES`) is
``surface:name=NAME[,scale=S,g=G,v_min=V]``: it carries its own μ, so its level is
scale·g·μ_peak (g = 9.81 m/s² unless given), whatever the plant's g·μmax.
Controller names are ``pd`` (G1, G2) and ``slip`` (G1, G2, G3). An observer SPEC is a
friction SPEC plus the gains K1 and K2. A road SPEC is ``uniform``,
``patch:start=X0,length=L,scale=S``, ``step:at=X0,scale=S`` or ``table:file=road.csv``
(columns x [m], scale [-]; see :class:`mjtraction.road.Road`). The controller ``brake:u=U``
is an open-loop dry-friction brake of capacity U [m/s²].

Plug-ins (:mod:`mjtraction.registry`, docs/extending.md): a friction, controller or road
name may be one registered by a decorator or an installed package's entry point, or a
direct reference ``module:Name`` to a class, the SPEC's keys after a second colon:
``mypkg.tyres:MyTyre:c1=1.2,scale=0.5``. Unknown names list what is registered.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

from mjtraction.control.devices import Actuator, Sensors
from mjtraction.control.laws import CONTROLLERS as _LAWS
from mjtraction.control.laws import Controller
from mjtraction.control.mpc import MPCController
from mjtraction.control.observer import SlipObserver
from mjtraction.control.slipcontrol import SLIP_CONTROLLERS
from mjtraction.errors import SpecError
from mjtraction.friction import FRICTION_MODELS, SURFACES, FrictionModel, surface
from mjtraction.params import PlantParams
from mjtraction.registry import Registry, split_reference, subclass_of
from mjtraction.road import KINDS, PROFILES, Profile, Road

CONTROLLERS: Registry[type[Controller]] = Registry(
    "controllers",
    "controller",
    {**_LAWS, **SLIP_CONTROLLERS, MPCController.name: MPCController},
    subclass_of(Controller, "a controller"),
)
"""Every controller a SPEC can name: the paper's laws, mjtraction.control.slipcontrol's and
plug-ins (:mod:`mjtraction.registry`)."""

__all__ = [
    "SpecError",
    "make_actuator",
    "make_controller",
    "make_estimator",
    "make_friction",
    "make_observer",
    "make_road",
    "make_sensors",
    "parse_spec",
]


def parse_spec(text: str, what: str = "spec") -> tuple[str, dict[str, float]]:
    """Split ``name:key=value,...`` into the name and a dict of float values."""
    if not isinstance(text, str) or not text.strip():
        raise SpecError(f"{what} must be a non-empty string like 'name' or 'name:key=value'")
    name, _, rest = text.strip().partition(":")
    keys: dict[str, float] = {}
    for item in filter(None, (p.strip() for p in rest.split(","))):
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq or not key:
            raise SpecError(f"{what} {text!r}: '{item}' is not key=value")
        if key in keys:
            raise SpecError(f"{what} {text!r}: key '{key}' given twice")
        try:
            keys[key] = float(value)
        except ValueError:
            raise SpecError(f"{what} {text!r}: {key}={value!r} is not a number") from None
        if not math.isfinite(keys[key]):
            raise SpecError(f"{what} {text!r}: {key} must be finite, got {value!r}")
    return name.strip(), keys


def _fields(cls: type, skip: tuple[str, ...]) -> list[str]:
    return [f.name for f in dataclasses.fields(cls) if f.name not in skip]


def _build(cls: type, keys: dict[str, float], allowed: list[str], label: str, **fixed):
    unknown = sorted(set(keys) - set(allowed))
    if unknown:
        raise SpecError(
            f"unknown key(s) {', '.join(unknown)} for {label}; allowed: {', '.join(allowed)}"
        )
    try:
        return cls(**fixed, **keys)
    except (TypeError, ValueError) as e:  # TypeError: a plug-in's field without a default
        raise SpecError(f"{label}: {e}") from None


def _named(text: str, what: str, known: Registry[Any]) -> tuple[str, dict[str, float], str | None]:
    """(name, keys, reference): a SPEC split, its name a ``module:Name`` reference or not (a
    name the registry knows, ``coulomb:eps``, is a SPEC, whatever follows)."""
    ref, rest = split_reference(text) if isinstance(text, str) else (None, text)
    if ref is not None and ref.partition(":")[0] in known:
        ref = None
    if ref is None:
        return (*parse_spec(text, what), None)
    _, keys = parse_spec(f"x:{rest}", what)
    return ref, keys, ref


def _friction(name: str, keys: dict[str, float], g_mu_max: float, extra: tuple[str, ...] = ()):
    cls = FRICTION_MODELS.lookup(name)
    own = {k: v for k, v in keys.items() if k not in extra}
    scale = own.pop("scale", 1.0)
    if scale <= 0:
        raise SpecError(f"friction {name}: scale must be > 0, got {scale:g}")
    allowed = ["scale", *extra, *_fields(cls, ("level",))]
    return _build(cls, own, allowed, f"friction {name}", level=scale * g_mu_max)


_SURFACE_KEYS = ("scale", "g", "v_min")


def _surface_friction(text: str) -> FrictionModel:
    """``surface:name=NAME[,scale=S,g=G,v_min=V]``: a published surface's model."""
    usage = f"a surface is 'surface:name=NAME[,scale=S,g=G]', NAME one of {', '.join(SURFACES)}"
    _, _, rest = text.strip().partition(":")
    items = [p.strip() for p in rest.split(",") if p.strip()]
    named = [p.partition("=")[2].strip() for p in items if p.partition("=")[0].strip() == "name"]
    if len(named) != 1 or not named[0]:
        raise SpecError(f"friction {text!r}: {usage}")
    numbers = ",".join(p for p in items if p.partition("=")[0].strip() != "name")
    _, keys = parse_spec(f"surface:{numbers}", "friction")
    unknown = sorted(set(keys) - set(_SURFACE_KEYS))
    if unknown:
        raise SpecError(
            f"unknown key(s) {', '.join(unknown)} for friction surface; allowed: name, "
            f"{', '.join(_SURFACE_KEYS)}"
        )
    try:
        return surface(named[0]).friction(**keys)
    except ValueError as e:
        raise SpecError(f"friction surface: {e}") from None


def make_friction(spec: str | FrictionModel, g_mu_max: float = 1.0) -> FrictionModel:
    """A friction model from a SPEC, at level scale·g_mu_max [m/s²] (a ``surface:`` SPEC at
    its own level, scale·g·μ_peak)."""
    if isinstance(spec, FrictionModel):
        return spec
    if isinstance(spec, str) and spec.strip().partition(":")[0].strip() == "surface":
        return _surface_friction(spec)
    name, keys, _ = _named(spec, "friction", FRICTION_MODELS)
    return _friction(name, keys, g_mu_max)


def make_controller(spec: str | Controller, u_max: float | None = None) -> Controller:
    """A controller from a SPEC (``pd`` or ``slip``), saturated at ``u_max`` [m/s²]."""
    if isinstance(spec, Controller):
        return spec
    name, keys, _ = _named(spec, "controller", CONTROLLERS)
    cls = CONTROLLERS.lookup(name)
    allowed = _fields(cls, ("u_max",))
    return _build(cls, keys, allowed, f"controller {name}", u_max=u_max)


def make_observer(spec: str | SlipObserver | None, plant: PlantParams) -> SlipObserver | None:
    """An observer from a friction SPEC plus K1, K2; it knows the plant's c."""
    if spec is None or isinstance(spec, SlipObserver):
        return spec
    name, keys, _ = _named(spec, "observer", FRICTION_MODELS)
    gains = {k: keys[k] for k in ("K1", "K2") if k in keys}
    friction = _friction(name, keys, plant.g_mu_max, extra=("K1", "K2"))
    if friction.n_states:
        raise SpecError(f"observer friction must be static; '{name}' has a state")
    try:
        return SlipObserver(friction=friction, c=plant.c, **gains)
    except ValueError as e:
        raise SpecError(f"observer: {e}") from None


_ROAD_KEYS = {"uniform": (), "patch": ("start", "length", "scale"), "step": ("at", "scale")}


def make_road(spec: str | Road | Profile, **extra: float) -> Road:
    """A road from a SPEC (see the module doc) or a Profile; ``extra`` (grade, rolling,
    drag) are set on it. A Road passes through, with ``extra`` applied where given
    non-zero."""
    if isinstance(spec, Road):
        changes: dict[str, Any] = {k: v for k, v in extra.items() if v}
        return dataclasses.replace(spec, **changes) if changes else spec
    more: dict[str, Any] = extra  # grade, rolling, drag: Road's float fields
    if isinstance(spec, Profile):
        return _road(lambda: Road(mu_profile=spec, **more))
    if not isinstance(spec, str) or not spec.strip():
        raise SpecError("road must be a non-empty string like 'uniform' or 'patch:start=10'")
    name, _, rest = spec.strip().partition(":")
    name = name.strip()
    if name not in KINDS:  # a registered profile, a module:Name reference, or unknown
        pname, keys, _ = _named(spec, "road", PROFILES)
        cls = PROFILES.lookup(pname)
        profile = _build(cls, keys, _fields(cls, ()), f"road {pname}")
        return _road(lambda: Road(mu_profile=profile, **more))
    try:
        if name == "table":
            key, eq, path = rest.partition("=")
            if key.strip() != "file" or not eq or not path.strip():
                raise SpecError(f"road {spec!r}: a table road is 'table:file=PATH.csv'")
            return Road.from_csv(path.strip(), **extra)
        _, keys = parse_spec(spec, "road")
        allowed = _ROAD_KEYS[name]
        unknown = sorted(set(keys) - set(allowed))
        if unknown:
            raise SpecError(
                f"unknown key(s) {', '.join(unknown)} for road {name}; allowed: "
                f"{', '.join(allowed) or '(none)'}"
            )
        if "at" in keys:
            keys["start"] = keys.pop("at")
        fields: dict[str, Any] = keys  # the spec's numbers, named as Road's fields
        return Road(kind=name, **fields, **more)
    except SpecError:
        raise
    except ValueError as e:
        raise SpecError(str(e) if str(e).startswith(("road", "grade")) else f"road: {e}") from None


def _road(make: Callable[[], Road]) -> Road:
    try:
        return make()
    except ValueError as e:
        raise SpecError(str(e) if str(e).startswith(("road", "grade")) else f"road: {e}") from None


def _device(cls: type, spec: str | Any, label: str):
    if spec is None:
        return cls()
    if isinstance(spec, cls):
        return spec
    text = spec if ":" in str(spec) else f"{label}:{spec}"
    name, keys = parse_spec(text, label)
    if name != label:
        raise SpecError(f"{label} SPEC must be '{label}:key=value,...', got {spec!r}")
    return _build(cls, keys, _fields(cls, ()), label)


def make_sensors(spec: str | Sensors | None) -> Sensors:
    """Sensors from ``sensors:noise_x=..,noise_v=..,noise_wheel=..,counts=..,radius=..,
    delay=..,seed=..,wheel=..,ground_speed=..,position=..,accelerometer=..,noise_accel=..``
    (or just the key=value list; the flags 0/1); ``encoders[:counts=..,noise=..,delay=..,
    undriven=..,accelerometer=..,noise_accel=..,seed=..,radius=..]``: a production set
    (:func:`mjtraction.control.devices.encoders`); None: ideal (full information)."""
    if isinstance(spec, str) and spec.split(":")[0].strip() == "encoders":
        from mjtraction.control.devices import encoders

        _, keys = parse_spec(spec, "sensors")
        allowed = ["counts", "noise", "delay", "undriven", "accelerometer", "noise_accel"]
        allowed += ["seed", "radius"]
        unknown = sorted(set(keys) - set(allowed))
        if unknown:
            raise SpecError(
                f"unknown key(s) {', '.join(unknown)} for sensors encoders; allowed: "
                f"{', '.join(allowed)}"
            )
        args: dict[str, Any] = dict(keys)
        for flag in ("undriven", "accelerometer"):
            if flag in args:
                args[flag] = bool(args[flag])
        try:
            return encoders(**args)
        except ValueError as e:
            raise SpecError(f"sensors encoders: {e}") from None
    return _device(Sensors, spec, "sensors")


def make_actuator(spec: str | Actuator | None) -> Actuator:
    """An actuator from ``actuator:lag=..,rate=..`` (or just the list); None: ideal."""
    return _device(Actuator, spec, "actuator")


def make_estimator(spec: str | Any | None) -> Any:
    """A friction estimator from ``friction[:window=..,tau=..,informative=..,level0=..]``
    (:class:`mjtraction.control.estimator.FrictionEstimator`); None: none."""
    from mjtraction.control.estimator import FrictionEstimator

    if spec is None or isinstance(spec, FrictionEstimator):
        return spec
    name, keys = parse_spec(spec, "estimator")
    if name != "friction":
        raise SpecError(f"unknown estimator '{name}'; allowed: friction")
    return _build(FrictionEstimator, keys, _fields(FrictionEstimator, ()), "estimator")
