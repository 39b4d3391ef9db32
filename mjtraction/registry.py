"""Extension points: friction models, controllers, road profiles, scenarios and engines of
anyone's, found by name by the API, the CLI, sweeps, the benchmark and the env.

Five registries, one per kind, each a read-only mapping name -> object that holds the
built-ins and what was registered (:class:`Registry`):

=============  ==================================================  ===========================
kind           registry                                            what is registered
=============  ==================================================  ===========================
friction       :data:`mjtraction.friction.FRICTION_MODELS`         a FrictionModel subclass
controllers    :data:`mjtraction.specstrings.CONTROLLERS`          a Controller subclass
roads          :data:`mjtraction.road.PROFILES`                    a road Profile subclass
scenarios      :data:`mjtraction.studies.scenarios.SCENARIOS`      a Scenario (or a TOML path)
engines        :data:`mjtraction.engines.ENGINES`                  an Engine
=============  ==================================================  ===========================

Three ways in (docs/extending.md has a worked example of each):

1. **A decorator**, ``@register("friction", "my-tyre")`` (or ``@register_friction(...)``,
   ``register_controller``, ``register_road``, ``register_scenario``, ``register_engine``),
   in a module that is imported before the name is used. A process pool started with
   ``spawn`` does not import it: use 2 or 3 for parallel sweeps and the benchmark there.
2. **A Python entry point** in the group ``mjtraction.<kind>`` (``mjtraction.friction``,
   ``mjtraction.controllers``, ``mjtraction.roads``, ``mjtraction.scenarios``,
   ``mjtraction.engines``) of an installed package: ``my-tyre = mypkg.tyres:MyTyre``. The
   groups are read from the installed metadata on first use and each plug-in is imported
   only when its name is looked up; one that fails to import is named in a
   :class:`~mjtraction.errors.PluginError` with its cause (the CLI: exit 2, one line).
3. **A direct reference** ``module:Name`` wherever a SPEC takes a name:
   ``--friction mypkg.tyres:MyTyre:c1=1.2`` (the SPEC grammar with ``module:Name`` in place
   of the name; see :func:`split_reference`).

A registered name may not shadow a built-in's (a ValueError); an entry point that does is
ignored in favour of the built-in, and two installed packages registering one name are
refused by name when it is looked up.
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Callable, Iterator, Mapping
from importlib import metadata
from typing import Any, Generic, TypeVar, cast

from mjtraction.errors import PluginError

__all__ = [
    "KINDS",
    "Registry",
    "register",
    "register_controller",
    "register_engine",
    "register_friction",
    "register_road",
    "register_scenario",
    "registry",
    "split_reference",
    "subclass_of",
    "trusted_class",
]

T = TypeVar("T")

KINDS: dict[str, tuple[str, str]] = {
    "friction": ("mjtraction.friction.models", "FRICTION_MODELS"),
    "controllers": ("mjtraction.specstrings", "CONTROLLERS"),
    "roads": ("mjtraction.road", "PROFILES"),
    "scenarios": ("mjtraction.studies.scenarios", "SCENARIOS"),
    "engines": ("mjtraction.engines", "ENGINES"),
}
"""kind -> (module, attribute) of its registry; the entry-point group is 'mjtraction.<kind>'."""


class Registry(Mapping[str, T], Generic[T]):
    """Name -> object of one kind: the built-ins, the registered, the installed plug-ins.

    kind: one of :data:`KINDS` (its entry-point group is ``mjtraction.<kind>``); what: the
    word errors use ('friction', 'controller', ...); builtins: the package's own;
    check(label, obj) -> obj: refuses (ValueError naming ``label``) what is not of the kind,
    and may convert it (a scenario's TOML path to a Scenario).
    """

    def __init__(
        self,
        kind: str,
        what: str,
        builtins: Mapping[str, T],
        check: Callable[[str, Any], T],
    ) -> None:
        if kind not in KINDS:
            raise ValueError(f"registry kind must be one of {', '.join(KINDS)}, got {kind!r}")
        self.kind, self.what, self.group = kind, what, f"mjtraction.{kind}"
        self._check = check
        self._builtins: dict[str, T] = dict(builtins)
        self._own: dict[str, T] = {}  # registered by decorator or register()
        self._loaded: dict[str, T] = {}  # plug-ins imported so far
        self._points: dict[str, list[metadata.EntryPoint]] | None = None  # read on first use

    # -- the mapping ----------------------------------------------------------------------
    def _entry_points(self) -> dict[str, list[metadata.EntryPoint]]:
        if self._points is None:
            found: dict[str, list[metadata.EntryPoint]] = {}
            for ep in _installed().select(group=self.group):
                if ep.name not in self._builtins:  # a built-in's name stays the built-in's
                    found.setdefault(ep.name, []).append(ep)
            self._points = found
        return self._points

    def refresh(self) -> None:
        """Read the installed entry points again (after installing a plug-in in-process)."""
        _installed.cache_clear()
        self._points = None
        self._loaded.clear()

    def known(self) -> list[str]:
        """The built-in and registered names, without reading the installed plug-ins (for
        help texts: reading the metadata costs ~25 ms)."""
        return [*self._builtins, *self._own]

    def __iter__(self) -> Iterator[str]:
        seen = {**self._builtins, **self._own}
        yield from seen
        yield from (n for n in self._entry_points() if n not in seen)

    def __len__(self) -> int:
        return sum(1 for _ in self)

    def __contains__(self, name: object) -> bool:
        if not isinstance(name, str):
            return False
        return name in self._builtins or name in self._own or name in self._entry_points()

    def __getitem__(self, name: str) -> T:
        if name in self._builtins:
            return self._builtins[name]
        if name in self._own:
            return self._own[name]
        if name in self._loaded:
            return self._loaded[name]
        points = self._entry_points().get(name)
        if not points:
            raise KeyError(name)
        if len(points) > 1:
            dists = ", ".join(_dist(ep) for ep in points)
            raise PluginError(
                f"{self.what} {name!r} is registered by more than one installed package "
                f"({dists}) in entry-point group {self.group}: uninstall one"
            )
        ep = points[0]
        label = f"{self.what} plug-in {name!r} ({ep.value}, from {_dist(ep)})"
        try:
            obj = ep.load()
        except Exception as e:  # any failure of a plug-in's import is its own, named
            raise PluginError(f"{label} failed to load: {type(e).__name__}: {e}") from e
        try:
            self._loaded[name] = self._check(label, obj)
        except ValueError as e:
            raise PluginError(str(e)) from None
        return self._loaded[name]

    # -- registration and lookup ------------------------------------------------------------
    def register(self, name: str | None = None, obj: Any = None, *, replace: bool = False) -> Any:
        """Register ``obj`` as ``name`` (default: its ``name`` attribute); without ``obj``,
        a decorator. ``replace``: allow a name registered before (never a built-in's)."""

        def add(o: Any) -> Any:
            key = name if name is not None else getattr(o, "name", None)
            if not isinstance(key, str) or not key.strip() or ":" in key or "," in key:
                raise ValueError(
                    f"a {self.what} is registered under a non-empty name without ':' or ',', "
                    f"got {key!r}"
                )
            if key in self._builtins:
                raise ValueError(f"{self.what} {key!r} is a built-in's name: choose another")
            if key in self._own and not replace:
                raise ValueError(f"{self.what} {key!r} is registered already (replace=True)")
            self._own[key] = self._check(f"{self.what} {key!r}", o)
            return o

        return add if obj is None else add(obj)

    def holds_class(self, ref: str) -> bool:
        """True when ``module:QualName`` is a class registered here (by :meth:`register`, or
        an installed entry point's value, not imported by this test)."""
        for obj in (*self._own.values(), *self._loaded.values()):
            if isinstance(obj, type) and f"{obj.__module__}:{obj.__qualname__}" == ref:
                return True
        return any(ep.value.strip() == ref for eps in self._entry_points().values() for ep in eps)

    def unregister(self, name: str) -> None:
        """Remove a name registered by :meth:`register` (a KeyError for any other)."""
        del self._own[name]

    def lookup(self, name: str) -> T:
        """The object registered as ``name``, or a ``module:Name`` reference imported; an
        unknown name is a PluginError listing the registered names."""
        if not isinstance(name, str):
            raise PluginError(f"a {self.what} name must be a string, got {name!r}")
        ref, _ = split_reference(name)
        if ref is not None and ref == name.strip() and ref.partition(":")[0] not in self:
            return self.resolve(ref)
        try:
            return self[name]
        except KeyError:
            raise PluginError(
                f"unknown {self.what} {name!r}; allowed: {', '.join(self)} "
                f"(or module:Name, or a plug-in in entry-point group {self.group})"
            ) from None

    def resolve(self, ref: str) -> T:
        """``module:Name`` (``Name`` may be dotted: ``Outer.Inner``) imported and checked."""
        module, _, attr = ref.partition(":")
        label = f"{self.what} {ref!r}"
        try:
            obj: Any = importlib.import_module(module.strip())
        except Exception as e:  # the user's module: its failure, named
            raise PluginError(f"{label}: cannot import {module!r}: {type(e).__name__}: {e}") from e
        for part in attr.strip().split("."):
            if not hasattr(obj, part):
                raise PluginError(f"{label}: module {module!r} has no {attr.strip()!r}")
            obj = getattr(obj, part)
        try:
            return self._check(label, obj)
        except ValueError as e:
            raise PluginError(str(e)) from None


def subclass_of(base: type, noun: str) -> Callable[[str, Any], Any]:
    """A registry's check: a frozen-dataclass subclass of ``base`` (its SPEC keys are the
    dataclass's fields), else a ValueError naming the label and what is wanted."""
    import dataclasses

    def check(label: str, obj: Any) -> Any:
        if not (isinstance(obj, type) and issubclass(obj, base) and dataclasses.is_dataclass(obj)):
            raise ValueError(
                f"{label} is {obj!r}, not {noun} (a @dataclass(frozen=True) subclass of "
                f"{base.__module__}.{base.__qualname__})"
            )
        return obj

    return check


@functools.cache
def _installed() -> metadata.EntryPoints:
    """Every installed entry point, read once per process (all groups: one scan)."""
    # Python >= 3.10 returns EntryPoints (typeshed still allows the older SelectableGroups)
    return cast("metadata.EntryPoints", metadata.entry_points())


def _dist(ep: metadata.EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    return f"{dist.name} {dist.version}" if dist is not None else "an unnamed distribution"


def _ident(text: str) -> bool:
    return bool(text) and all(p.isidentifier() for p in text.split("."))


def split_reference(text: str) -> tuple[str | None, str]:
    """``module:Name[:rest]`` -> ("module:Name", rest); anything else -> (None, text).

    A reference is a dotted module path, a colon and a dotted attribute name with no '='
    in it; the SPEC's ``key=value`` list may follow after a second colon. So
    ``mypkg.tyres:MyTyre:c1=1.2`` is a reference with keys c1, while ``pd:G1=1`` (a name
    and keys) and ``table:file=C:/road.csv`` are not. The lookups also read ``NAME:word``
    as a SPEC where NAME is a registered name (``coulomb:eps``: a missing ``=value``).
    """
    parts = text.strip().split(":", 2)
    if len(parts) >= 2 and _ident(parts[0].strip()) and _ident(parts[1].strip()):
        ref = f"{parts[0].strip()}:{parts[1].strip()}"
        return ref, parts[2] if len(parts) == 3 else ""
    return None, text


def registry(kind: str) -> Registry[Any]:
    """The registry of ``kind`` (see :data:`KINDS`), importing the layer that holds it."""
    if kind not in KINDS:
        raise ValueError(f"registry kind must be one of {', '.join(KINDS)}, got {kind!r}")
    module, attr = KINDS[kind]
    found: Registry[Any] = getattr(importlib.import_module(module), attr)
    return found


def trusted_class(ref: str) -> bool:
    """True when ``module:QualName`` is a plug-in class of any registry: a case file naming
    it may be rebuilt (mjtraction.files.caseio), as one naming mjtraction's own may."""
    return any(registry(kind).holds_class(ref) for kind in KINDS)


def register(kind: str, name: str | None = None, obj: Any = None, *, replace: bool = False) -> Any:
    """Register ``obj`` as ``name`` in the ``kind`` registry; without ``obj``, a decorator:
    ``@register("friction", "my-tyre")`` on a FrictionModel subclass."""
    return registry(kind).register(name, obj, replace=replace)


register_friction = functools.partial(register, "friction")
register_controller = functools.partial(register, "controllers")
register_road = functools.partial(register, "roads")
register_scenario = functools.partial(register, "scenarios")
register_engine = functools.partial(register, "engines")
