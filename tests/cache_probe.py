"""Run by tests/test_compile_cache.py in fresh subprocesses: one compiled run, numba's
cache counters, and the results of the compiled and the reference path.

    python tests/cache_probe.py ENGINE OUT.npz [MODULE:CLASS]

ENGINE: 'analytic' (the batched analytic engine, 18 cases of law (18) on Coulomb
friction), 'cart' (the per-case MuJoCo cart, ``Cart(compiled=True)``) or 'batch' (the
batched MuJoCo engine). MODULE:CLASS: a Controller class to use instead of law (18) (its
kernel then defines the law). The cache folder is the environment's
``MJTRACTION_CACHE_DIR``. Writes the compiled path's signals and the reference path's
(``compiled=False``: the NumPy step, the Python passive callback) to OUT.npz and prints
one JSON line: numba's cache hits and misses summed over the compiled functions this
process built, and their cache paths (None: not cached on disk).
"""

from __future__ import annotations

import importlib
import json
import sys

import numpy as np

from mjtraction import Case
from mjtraction.engines import analytic_compiled, cart_batch_compiled, compiled, simulate_batch
from mjtraction.engines.cart import Cart

SIGNALS = ("x", "v", "v_s", "u", "f")


def main() -> None:
    engine, out = sys.argv[1], sys.argv[2]
    base = Case.from_specs(friction="coulomb", controller="pd", duration=2.0, output_dt=0.01)
    if len(sys.argv) > 3:
        module, name = sys.argv[3].split(":")
        base = base.replace(controller=getattr(importlib.import_module(module), name)())
    cases = [base.replace(x_r=x) for x in np.linspace(0.5, 8.0, 18)]
    if engine == "analytic":
        fast = simulate_batch(cases, "analytic", compiled=True)
        ref = simulate_batch(cases, "analytic", compiled=False)
        table = analytic_compiled._steppers
    elif engine == "cart":
        fast = Cart(base, compiled=True).run()
        ref = Cart(base, compiled=False).run()
        table = compiled._loops
    elif engine == "batch":
        fast = simulate_batch(cases, "mujoco", compiled=True)
        ref = simulate_batch(cases, "mujoco", compiled=False)
        table = cart_batch_compiled._loops
    else:
        raise SystemExit(f"unknown engine {engine!r}")
    arrays = {f"fast_{k}": getattr(fast, k) for k in SIGNALS}
    arrays |= {f"ref_{k}": getattr(ref, k) for k in SIGNALS}
    np.savez(out, **arrays)
    stats = [fn.stats for fn in table.values()]
    print(
        json.dumps(
            {
                "built": len(stats),
                "hits": sum(sum(s.cache_hits.values()) for s in stats),
                "misses": sum(sum(s.cache_misses.values()) for s in stats),
                "paths": [s.cache_path for s in stats],
            }
        )
    )


if __name__ == "__main__":
    main()
