"""The closed loop: :mod:`.loop` composes friction, law, observer, devices and road once
(:class:`ClosedLoop`, what the Python and NumPy paths call); :mod:`.step` is the one scalar
per-step definition the compiled loops are generated from (:mod:`.compile`)."""

from mjtraction.closedloop.loop import (
    BRAKE_RATE,
    RUNAWAY,
    ClosedLoop,
    saturate,
    stack,
    structure_key,
)

__all__ = ["BRAKE_RATE", "RUNAWAY", "ClosedLoop", "saturate", "stack", "structure_key"]
