"""Every command fuzzed in-process (scripts/fuzz_cli.py: the generator, the stand-ins and the
checks, with full-disk and 255/256-byte targets), 50 seeded examples here; the script runs
1,000 or more (`python scripts/fuzz_cli.py --runs 1000`). Each example: exit 0, 1 or 2, no
traceback, a failure says why, no temp file, all outputs or none, no hang."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(os.name != "posix", reason="SIGALRM guard")

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "fuzz_cli.py"


def _fuzz_module():
    if "fuzz_cli" in sys.modules:
        return sys.modules["fuzz_cli"]
    spec = importlib.util.spec_from_file_location("fuzz_cli", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["fuzz_cli"] = mod  # its dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def test_every_command_exits_cleanly_on_50_seeded_examples():
    fuzz = _fuzz_module()
    counts, problems = fuzz.fuzz(50, seed=25)
    assert not problems, "\n".join(problems)
    # the draw reaches what it is for: several commands, runs that finish, full disks
    assert counts["exit 0"] >= 5 and counts["exit 2"] >= 5, counts
    assert counts["target full"] >= 2 and counts["target 256"] >= 1, counts
    assert sum(1 for k in counts if k.startswith("command ")) >= 10, counts


def test_the_full_disk_stand_in_fails_writes_and_only_those(tmp_path):
    fuzz = _fuzz_module()
    path = tmp_path / "f.txt"
    with fuzz.full_disk():
        with pytest.raises(OSError, match="No space left"), open(path, "w") as f:
            f.write("x")
        with pytest.raises(OSError, match="No space left"):
            path.write_bytes(b"x")
        fd = os.open(tmp_path / "g.bin", os.O_WRONLY | os.O_CREAT)
        with pytest.raises(OSError, match="No space left"):
            os.write(fd, b"x")
        os.close(fd)
        assert (tmp_path / "f.txt").read_text() == ""  # reading works; the file was made
    path.write_text("fine")  # and after it, writes work again
    assert path.read_text() == "fine"
