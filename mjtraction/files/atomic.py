"""Output files written whole or not at all: a temp file beside the target, then a rename.

A crash or an exception mid-write leaves the previous file (or none), never a truncated one.

Temp files are named ``.<name>.mjtraction-tmp-<host>-<pid>-<random><suffix>`` (``<name>``
shortened so that the whole fits in 255 bytes, ``<host>`` six hex digits of this machine's
hostname hash). An exception (the CLI turns SIGTERM into one) removes its temp file; one left
by a process that was SIGKILLed is removed by the next write into the same folder from this
machine, once that process is gone (:func:`remove_stale_temps`). A live process's temp file,
or one from another host (a shared file system), is never touched.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import secrets
import socket
from collections.abc import Iterator
from pathlib import Path

__all__ = [
    "TEMP_MARK",
    "atomic_path",
    "atomic_paths",
    "check_output_path",
    "remove_stale_temps",
    "save_figure",
    "write_text",
]

TEMP_MARK = ".mjtraction-tmp-"
NAME_MAX = 255  # bytes in one path component where the file system does not say
_HOST = hashlib.sha256(socket.gethostname().encode()).hexdigest()[:6]
_TEMP = re.compile(
    re.escape(TEMP_MARK) + r"(?P<host>[0-9a-f]{6})-(?P<pid>\d+)-[0-9a-f]{8}(\.[^.]*)?$"
)


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` exists (signal 0; another user's process counts as alive)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def remove_stale_temps(folder: str | os.PathLike[str]) -> list[Path]:
    """Remove this module's temp files in ``folder`` whose writer (same host) is dead.

    Returns the paths removed. POSIX only (elsewhere nothing is removed): the writer's pid
    is probed with signal 0. A pid reused by another process keeps its file (the safe side).
    """
    if os.name != "posix":
        return []
    removed = []
    try:
        entries = list(os.scandir(os.fspath(folder)))
    except OSError:
        return []
    for entry in entries:
        if not entry.name.startswith(".") or TEMP_MARK not in entry.name:
            continue
        m = _TEMP.search(entry.name)
        if m is None or m["host"] != _HOST:
            continue
        pid = int(m["pid"])
        if pid == os.getpid() or process_alive(pid):
            continue
        try:
            if entry.is_file(follow_symlinks=False):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:  # gone meanwhile, or not ours to remove
            pass
    return removed


def _name_max(folder: Path) -> int:
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError, AttributeError):
        return NAME_MAX


def _new_temp(path: Path) -> Path:
    """Create an empty temp file (mode 0600) for ``path`` in its folder and return it.

    OSError as the file system reports it (read-only, no space, name too long, ...).
    """
    remove_stale_temps(path.parent)
    for _ in range(100):
        tail = f"{TEMP_MARK}{_HOST}-{os.getpid()}-{secrets.token_hex(4)}{path.suffix}"
        head = f".{path.name}"
        room = _name_max(path.parent) - len(os.fsencode(tail))
        while head and len(os.fsencode(head)) > room:
            head = head[:-1]
        tmp = path.parent / f"{head or '.'}{tail}"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:
            continue
        os.close(fd)
        return tmp
    raise FileExistsError(f"no free temp name beside {path}")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temp path (same folder and suffix) to write; on success it becomes ``path``.

    The file gets the permissions a plain new file would (mkstemp's are 0600).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _new_temp(path)
    try:
        yield tmp
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_paths(*paths: str | os.PathLike) -> Iterator[list[Path]]:
    """Several outputs as a unit: yield temp paths; all replace their targets, or none.

    Every temp file is written whole before the first rename. If a rename fails, the
    targets already replaced are restored from their previous contents (or removed when
    they did not exist), so a command never leaves a mixed set.
    """
    targets = [Path(p) for p in paths]
    temps: list[Path] = []
    try:
        for t in targets:
            t.parent.mkdir(parents=True, exist_ok=True)
            temps.append(_new_temp(t))
        yield temps
        umask = os.umask(0)
        os.umask(umask)
        backups: list[tuple[Path, bytes | None]] = []
        try:
            for t, tmp in zip(targets, temps, strict=True):
                backups.append((t, t.read_bytes() if t.is_file() else None))
                os.chmod(tmp, 0o666 & ~umask)
                os.replace(tmp, t)
        except BaseException:
            for t, old in backups[:-1] if backups else []:
                if old is None:
                    t.unlink(missing_ok=True)
                else:
                    t.write_bytes(old)
            raise
    finally:
        for tmp in temps:
            tmp.unlink(missing_ok=True)


def check_output_path(path: str | os.PathLike, what: str = "output") -> Path:
    """Raise ValueError unless ``path`` can be written by this module, before any work.

    The folder must exist and take a new file (tried with a temp file of the name the
    atomic write will use: this finds a read-only folder or file system, no space, ...);
    the name must fit the file system (255 bytes on most); ``path`` must not be a folder.
    """
    path = Path(path)
    parent = path.parent
    limit = _name_max(parent) if parent.is_dir() else NAME_MAX
    if len(os.fsencode(path.name)) > limit:
        raise ValueError(
            f"{what} {str(path)!r}: the name is {len(os.fsencode(path.name))} bytes long, "
            f"the file system allows {limit}"
        )
    if path.is_dir():
        raise ValueError(f"{what} {str(path)!r} is a folder; give a file name")
    if not parent.exists():
        raise ValueError(f"{what} {str(path)!r}: folder {str(parent)!r} does not exist")
    if not parent.is_dir():
        raise ValueError(f"{what} {str(path)!r}: {str(parent)!r} is not a folder")
    try:
        os.unlink(_new_temp(path))
    except OSError as e:
        raise ValueError(f"{what} {str(path)!r} cannot be written: {e.strerror or e}") from None
    return path


def save_figure(fig, path: str | os.PathLike, *, dpi: int = 110) -> Path:
    """Save a matplotlib figure atomically and close it."""
    import matplotlib.pyplot as plt

    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi)
    finally:
        plt.close(fig)
    return Path(path)


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write UTF-8 text atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)
