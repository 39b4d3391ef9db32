"""An output folder written whole or not at all: built beside it, then swapped in.

:func:`building` yields a fresh temporary sibling ``.DIR.tmp-PID-XXXX`` to write into. When
the block finishes, the previous ``DIR`` (if any) is renamed aside to ``.DIR.old-PID-XXXX``,
the new one renamed in, and the old one removed. When the block raises (or SIGTERM arrives),
the temporary folder is removed and ``DIR`` is untouched. A SIGKILL can leave a temporary
sibling behind; the next build of the same ``DIR`` removes those whose process is gone.

:func:`check_out_dir` finds every reason the swap could not happen before any work starts.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import tempfile
import threading
import warnings
from collections.abc import Iterator
from pathlib import Path

from ..atomic import process_alive

__all__ = ["MARKERS", "building", "check_out_dir"]

# A non-empty folder is only replaced if it holds one of these: it is a previous output.
MARKERS = ("manifest.json", "report.md")
_TAG_LEN = len(".tmp-4194304-xxxxxxxx")  # what the temp/aside names add to DIR's name


def _sibling_re(name: str) -> re.Pattern:
    return re.compile(rf"\.{re.escape(name)}\.(?:tmp|old)-(\d+)-")


def check_out_dir(out: str | os.PathLike) -> Path:
    """The absolute path of ``out`` if it can be built and swapped in, else ValueError.

    ``out`` may be missing (its parents are created) or a folder from a previous run (one
    holding a file of :data:`MARKERS`) or empty. Refused: a file; a non-empty folder that is
    no previous output; the current folder or one above it; a path under a file; a parent
    that is not writable; a name too long for the temporary sibling.
    """
    raw = os.fspath(out)
    if not raw:
        raise ValueError("--out must name a folder, got ''")
    path = Path(raw).expanduser().resolve()
    if path.parent == path:
        raise ValueError(f"--out {raw!r} is the file system root")
    if path.exists() and not path.is_dir():
        raise ValueError(f"--out {raw!r} exists and is not a folder")
    cwd = Path.cwd().resolve()
    if path == cwd or path in cwd.parents:
        raise ValueError(f"--out {raw!r} is the current folder or contains it; name a sub-folder")
    if path.is_dir() and any(path.iterdir()) and not any((path / m).is_file() for m in MARKERS):
        raise ValueError(
            f"--out {raw!r} is a non-empty folder that is not a previous reproduction "
            f"(no {' or '.join(MARKERS)}); it would be replaced: name a new or empty folder"
        )
    base = path.parent
    while not base.exists():
        base = base.parent
    if not base.is_dir():
        raise ValueError(f"--out {raw!r}: {base} is not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise ValueError(f"--out {raw!r}: {base} is not writable")
    try:
        name_max = os.pathconf(base, "PC_NAME_MAX")
    except (OSError, ValueError):
        name_max = 255
    if len(os.fsencode(path.name)) + 1 + _TAG_LEN > name_max:
        raise ValueError(
            f"--out {raw!r}: the folder name is too long ({len(path.name)} characters; at most "
            f"{name_max - 1 - _TAG_LEN} leave room for the temporary sibling)"
        )
    return path


def _remove_stale(path: Path) -> None:
    """Remove temp/aside siblings of ``path`` left by processes that no longer run."""
    pattern = _sibling_re(path.name)
    for entry in path.parent.iterdir():
        m = pattern.match(entry.name)
        if m and entry.is_dir() and not entry.is_symlink() and not process_alive(int(m.group(1))):
            shutil.rmtree(entry, ignore_errors=True)


def _swap(new: Path, path: Path) -> None:
    if not path.exists():
        os.rename(new, path)
        return
    old = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.old-{os.getpid()}-"))
    os.rename(path, old)  # onto the empty folder mkdtemp made: rename(2) replaces it
    try:
        os.rename(new, path)
    except BaseException:
        os.rename(old, path)
        raise
    try:
        shutil.rmtree(old)
    except OSError as e:  # the new output is in place; only the old copy is left over
        warnings.warn(f"could not remove the previous output {old}: {e}", stacklevel=3)


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
    """While inside, SIGTERM raises SystemExit (so cleanup runs) unless a handler is set."""
    main = threading.current_thread() is threading.main_thread()
    if not main or signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        yield
        return

    def handler(signum, frame):
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


@contextlib.contextmanager
def building(out: str | os.PathLike) -> Iterator[Path]:
    """Yield an empty temporary folder; on success it replaces ``out`` (see module doc)."""
    path = check_out_dir(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale(path)
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.tmp-{os.getpid()}-"))
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)  # mkdtemp's 0700 is not what a plain mkdir gives
        with _sigterm_raises():
            yield tmp
            _swap(tmp, path)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
