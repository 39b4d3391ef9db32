"""``python -m mjtraction.cli``: the command line."""

import sys

from mjtraction.cli import main

sys.exit(main())
