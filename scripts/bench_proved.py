"""What the proved-region section adds to ``mjtraction reproduce``: its LMIs and its files.

    PYTHONPATH=. python scripts/bench_proved.py [--repeat 5]

Builds the analytic law (18) map the reproduction runs (default Settings: 16 steps × 16
G2), then times, interleaved over ``--repeat`` rounds in one process (Clarabel already
imported after the first round, as in a reproduce run after the first LMI):
mjtraction.paper.proved.run_proved (16 proved steps on the 7-point scan, the two key
numbers, 16 predicted steps) and write_files (proved_map.png and .csv). Prints min /
median per phase, and the first round (cold: the solver's import) on its own.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from mjtraction.files.atomic import save_figure
from mjtraction.paper import Settings
from mjtraction.paper.proved import run_proved, write_files
from mjtraction.paper.records import Reproduction
from mjtraction.studies.sweep import pd_step_map


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    s = Settings()
    ds = pd_step_map("analytic", steps=s.pd_map_steps, G2=s.pd_map_G2, progress=False)
    times: dict[str, list[float]] = {"run_proved": [], "write_files": []}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(a.repeat + 1):
            t0 = time.perf_counter()
            errors: dict[str, str] = {}
            proved = run_proved({"analytic": ds}, errors)
            t1 = time.perf_counter()
            assert proved and not errors, errors
            rep = Reproduction(s, (), {}, {}, {}, None, {}, proved=proved)
            write_files(rep, Path(tmp), lambda f, p: save_figure(f, p, dpi=100))
            t2 = time.perf_counter()
            times["run_proved"].append(t1 - t0)
            times["write_files"].append(t2 - t1)
    for k, v in times.items():
        warm = v[1:]
        print(
            f"{k:12s} cold {v[0]:.2f} s; warm min {min(warm):.2f} s, "
            f"median {statistics.median(warm):.2f} s ({a.repeat} rounds)"
        )
    print(f"pd_proved {proved['pd_proved']:.4f} m, slip_proved {proved['slip_proved']:.4f} m")


if __name__ == "__main__":
    main()
