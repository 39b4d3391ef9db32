"""The package's exceptions, in a module of their own so that every layer can raise them."""

from __future__ import annotations

__all__ = [
    "Diverged",
    "NativeFrictionWarning",
    "PluginError",
    "SchedulerError",
    "SimulationError",
    "SlowPathWarning",
    "SpecError",
]


class SimulationError(RuntimeError):
    """A simulation that failed (numerically, or a solver that gave up)."""


class Diverged(SimulationError):
    """The closed loop ran away: a state left the bound or stopped being finite.

    t: the simulated time [s] at which it was detected (NaN if unknown).
    """

    def __init__(self, message: str, t: float = float("nan")) -> None:
        super().__init__(message)
        self.t = t


class SpecError(ValueError):
    """A SPEC string (mjtraction.specstrings) that names an unknown model or key, or a bad
    value."""


class PluginError(SpecError):
    """A plug-in (mjtraction.registry) that cannot be used: an unknown name, a ``module:Name``
    that does not import or is not of its kind, an installed entry point that fails to load.
    A ValueError, so the CLI reports it on one line with exit status 2."""


class SchedulerError(RuntimeError):
    """A Dask scheduler that cannot run the work: no worker joined it, or all of them were
    lost, for longer than the wait allowed, or the scheduler itself went away."""


class SlowPathWarning(UserWarning):
    """A model of yours keeps a run off the compiled path (or is ignored by the engine).

    Issued once per model class per process (:mod:`mjtraction.engines.paths`); the result's
    ``path`` and ``path_reason`` say the same for every run. Silence it by asking for the
    Python path explicitly (``compiled=False``) or with :func:`warnings.filterwarnings`.
    """


class NativeFrictionWarning(UserWarning):
    """``contact='native'`` with a case friction other than the default: MuJoCo's own
    contact friction acts, the case's model is ignored (once per friction class per process).
    """
