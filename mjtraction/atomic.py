"""Output files written whole or not at all: a temp file beside the target, then a rename.

A crash or an exception mid-write leaves the previous file (or none), never a truncated one.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "atomic_paths", "check_output_path", "save_figure", "write_text"]


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temp path (same folder and suffix) to write; on success it becomes ``path``.

    The file gets the permissions a plain new file would (mkstemp's are 0600).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(fd)
    try:
        yield Path(tmp)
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
            fd, name = tempfile.mkstemp(dir=t.parent, prefix=f".{t.name}.", suffix=t.suffix)
            os.close(fd)
            temps.append(Path(name))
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
    atomic write will use: this finds a read-only folder or file system, a name too long
    once the temp suffix is added, ...); ``path`` must not be a folder.
    """
    path = Path(path)
    parent = path.parent
    if path.is_dir():
        raise ValueError(f"{what} {str(path)!r} is a folder; give a file name")
    if not parent.exists():
        raise ValueError(f"{what} {str(path)!r}: folder {str(parent)!r} does not exist")
    if not parent.is_dir():
        raise ValueError(f"{what} {str(path)!r}: {str(parent)!r} is not a folder")
    try:
        fd, tmp = tempfile.mkstemp(dir=parent, prefix=f".{path.name}.", suffix=path.suffix)
    except OSError as e:
        raise ValueError(f"{what} {str(path)!r} cannot be written: {e.strerror or e}") from None
    os.close(fd)
    os.unlink(tmp)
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
