#!/usr/bin/env python3
"""Regenerate the paper's Figures 5-9, the describing-function study, the videos and the report.

Same as ``mjtraction reproduce``; run from a checkout:

    python scripts/reproduce_paper.py --out out          # everything (a few minutes)
    python scripts/reproduce_paper.py --out /tmp/q --quick --no-videos

Options are those of ``mjtraction reproduce --help``. The folder is replaced whole when the
run completes (a failed or stopped run leaves the previous one); from Python the same is
``mjtraction.paper.reproduce(out, settings)``.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mjtraction.cli import main

if __name__ == "__main__":
    sys.exit(main(["reproduce", *sys.argv[1:]]))
