"""An output folder written whole or not at all, and only over a folder of our own.

:func:`building` yields a fresh temporary sibling ``.DIR.tmp-PID-XXXX`` to write into. When
the block finishes, the marker :data:`mjtraction.files.marker.MARKER` (the command and every file
written) is added, the previous ``DIR`` (if any) is renamed aside to ``.DIR.old-PID-XXXX``,
the new one renamed in, and the old one removed (:data:`SWAP_STEPS`). When the block raises
(or SIGTERM arrives), the temporary folder is removed and ``DIR`` is untouched.

A SIGKILL at any step loses neither copy: before ``DIR`` is renamed aside it is intact; after
that, the next check of the same ``DIR`` (:func:`check_out_dir`) finds ``DIR`` missing and a
full ``.DIR.old-*`` of a dead process, and renames it back (with a warning); an aside copy is
removed only while a complete ``DIR`` of ours is in place, a temporary one (never the only
copy of anything) once its process is gone.

:func:`check_out_dir` finds every reason the swap could not happen before any work starts;
among them a non-empty ``DIR`` that this command did not make (no marker, another command's,
or a file the marker does not list: a user's), which is never replaced.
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

from mjtraction.files.atomic import process_alive
from mjtraction.files.marker import foreign_entry, write_marker

__all__ = ["KILL_AFTER_ENV", "SWAP_STEPS", "building", "check_out_dir"]

_TAG_LEN = len(".tmp-4194304-xxxxxxxx")  # what the temp/aside names add to DIR's name
# The swap's steps, in order; the test hook below can SIGKILL the process after each.
SWAP_STEPS = ("built", "aside-made", "moved-away", "moved-in", "removed")
KILL_AFTER_ENV = "MJTRACTION_TEST_KILL_AFTER"  # a step's name: SIGKILL after it (tests only)


def _after(step: str) -> None:
    """The test hook: SIGKILL this process after ``step`` if :data:`KILL_AFTER_ENV` says so."""
    if os.environ.get(KILL_AFTER_ENV) == step:
        os.kill(os.getpid(), signal.SIGKILL)


def _sibling_re(name: str) -> re.Pattern:
    return re.compile(rf"\.{re.escape(name)}\.(tmp|old)-(\d+)-")


def _stale_siblings(path: Path, kind: str) -> list[Path]:
    """The ``kind`` ('tmp' or 'old') siblings of ``path`` whose process is gone."""
    pattern = _sibling_re(path.name)
    found = []
    try:
        entries = list(path.parent.iterdir())
    except OSError:
        return []
    for entry in entries:
        m = pattern.match(entry.name)
        if (
            m
            and m.group(1) == kind
            and entry.is_dir()
            and not entry.is_symlink()
            and not process_alive(int(m.group(2)))
        ):
            found.append(entry)
    return sorted(found)


def _restore_aside(path: Path) -> None:
    """Put back the previous output a killed swap left aside, if ``path`` is missing/empty."""
    if path.is_symlink() or (path.exists() and (not path.is_dir() or any(path.iterdir()))):
        return
    full = [p for p in _stale_siblings(path, "old") if any(p.iterdir())]
    if not full:
        return
    old = max(full, key=lambda p: p.stat().st_mtime_ns)  # the latest, if ever several
    os.rename(old, path)  # onto a missing or empty folder
    warnings.warn(
        f"restored the previous output {path} from {old.name} (a run was killed while "
        "swapping its output in)",
        stacklevel=3,
    )


def check_out_dir(out: str | os.PathLike, command: str = "reproduce") -> Path:
    """The absolute path of ``out`` if it can be built and swapped in, else ValueError.

    ``out`` may be missing (its parents are created), empty, or a previous output of
    ``command`` (its marker names ``command`` and lists every file in it). Refused: a file;
    a non-empty folder that is not, naming the first entry of it that is not ours; the
    current folder or one above it; a path under a file; a parent that is not writable; a
    name too long for the temporary sibling. A previous output left aside by a run killed
    mid-swap is first put back in place (module doc).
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
    if path.parent.is_dir():
        try:
            _restore_aside(path)
        except OSError as e:
            raise ValueError(f"--out {raw!r}: cannot restore the previous output: {e}") from None
    why = foreign_entry(path, command)
    if why is not None:
        raise ValueError(
            f"--out {raw!r} {why} (not a previous output of this command); it would be "
            "replaced: name a new or empty folder"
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


def _remove_stale(path: Path, command: str) -> None:
    """Remove temp siblings of ``path`` left by processes that no longer run, and their
    aside copies while ``path`` is a complete output of ``command`` (never the only copy)."""
    for entry in _stale_siblings(path, "tmp"):
        shutil.rmtree(entry, ignore_errors=True)
    ours = path.is_dir() and any(path.iterdir()) and foreign_entry(path, command) is None
    for entry in _stale_siblings(path, "old"):
        if ours or not any(entry.iterdir()):
            shutil.rmtree(entry, ignore_errors=True)


def _swap(new: Path, path: Path) -> None:
    if not path.exists():
        os.rename(new, path)
        _after("moved-in")
        return
    old = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.old-{os.getpid()}-"))
    _after("aside-made")
    os.rename(path, old)  # onto the empty folder mkdtemp made: rename(2) replaces it
    _after("moved-away")
    try:
        os.rename(new, path)
    except BaseException:
        os.rename(old, path)
        raise
    _after("moved-in")
    try:
        shutil.rmtree(old)
    except OSError as e:  # the new output is in place; only the old copy is left over
        warnings.warn(f"could not remove the previous output {old}: {e}", stacklevel=3)
    _after("removed")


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
def building(out: str | os.PathLike, command: str = "reproduce") -> Iterator[Path]:
    """Yield an empty temporary folder; on success it gets ``command``'s marker listing
    every file in it, and replaces ``out`` (see module doc)."""
    path = check_out_dir(out, command)
    path.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale(path, command)
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.tmp-{os.getpid()}-"))
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)  # mkdtemp's 0700 is not what a plain mkdir gives
        with _sigterm_raises():
            yield tmp
            write_marker(tmp, command)
            _after("built")
            _swap(tmp, path)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
