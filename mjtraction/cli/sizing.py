"""Work sized before it starts: each long command counts its work (cases, bisection runs,
atlas entries) from its arguments and refuses more than a stated limit, unless the user
raises the limit with the command's ``--max-...`` option (exit 2, one line naming both)."""

from __future__ import annotations

import argparse
import math

from mjtraction.cli.options import UsageError

__all__ = ["MAX_ATLAS_ENTRIES", "MAX_BISECTION_RUNS", "MAX_SWEEP_CASES", "add_limit",
           "bisection_runs", "check_work"]  # fmt: skip

# The defaults: what finishes in minutes on a 2-core machine (measured there, loaded).
MAX_SWEEP_CASES = 20_000  # analytic: ~5 ms a case-minute of simulated time on one core
MAX_BISECTION_RUNS = 24  # --rtol 6e-8; the default 1e-4 takes 14 (each run 1-5 s)
MAX_ATLAS_ENTRIES = 32  # the default atlas has 24 (each a MuJoCo bisection: ~10 s)


def add_limit(p: argparse.ArgumentParser, flag: str, default: int, what: str) -> None:
    """``flag`` (e.g. '--max-cases'): an integer limit on ``what`` with its default."""
    p.add_argument(
        flag, type=int, default=default, metavar="N",
        help=f"refuse more than N {what} (default: %(default)s); raise it to run more",
    )  # fmt: skip


def check_work(amount: int, limit: int, what: str, flag: str, cause: str) -> None:
    """Refuse ``amount`` of ``what`` (made by ``cause``, an option) above ``limit``."""
    if limit < 1:
        raise UsageError(f"{flag} must be >= 1, got {limit}")
    if amount > limit:
        raise UsageError(
            f"{cause} gives {amount:,} {what}, more than {flag} {limit:,}; "
            f"pass {flag} {amount} to run them"
        )


def bisection_runs(rtol: float) -> int:
    """Runs a bisection needs to narrow a bracket [a, 2a] to a relative width ``rtol``
    (after the bracketing runs): ceil(log2(1/rtol))."""
    return max(1, math.ceil(math.log2(1.0 / rtol)))
