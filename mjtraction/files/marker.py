"""Folders that are mjtraction's alone: the marker ``.mjtraction.json`` says who made them.

A command that replaces, cleans or fills a whole folder (``reproduce --out``, ``atlas
--out``, ``sweep --store``) writes :data:`MARKER` into it: the command's name, the files it
wrote (paths relative to the folder) and, for a folder that grows as the command runs (the
store's chunks), name patterns of the files it adds. Before it touches a non-empty folder
the command checks (:func:`check_ours`) that the marker names the same command and that
every entry is one it wrote; anything else (no marker, another command's, a file the list
does not hold: a user's file) refuses the folder with one line naming it and the file, so
nothing of a user's is ever replaced or deleted.

The atomic writes' temp files (:data:`mjtraction.files.atomic.TEMP_MARK`) are the package's own
and always allowed, and so is a folder in the place of a file of ours (an empty one loses
nothing; what is in it is judged entry by entry).
"""

from __future__ import annotations

import fnmatch
import json
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from mjtraction.files.atomic import TEMP_MARK, write_text

__all__ = [
    "MARKER",
    "Marker",
    "check_ours",
    "files_under",
    "foreign_entry",
    "read_marker",
    "write_marker",
]

MARKER = ".mjtraction.json"
_MAX_BYTES = 64 << 20  # a marker larger than this is not one of ours (read before parsing)


@dataclass(frozen=True)
class Marker:
    """What :data:`MARKER` holds.

    command: the command that made the folder (e.g. 'reproduce'); files: the paths it wrote,
    relative, '/'-separated; patterns: fnmatch patterns of names (relative paths) it may add
    later (the store's 'chunk-*.npz').
    """

    command: str
    files: tuple[str, ...] = ()
    patterns: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.command, str) or not self.command:
            raise ValueError(f"command must be a non-empty string, got {self.command!r}")
        for what, items in (("files", self.files), ("patterns", self.patterns)):
            if not all(isinstance(f, str) and f for f in items):
                raise ValueError(f"{what} must be non-empty strings, got {items!r}")

    def holds(self, rel: str) -> bool:
        """Whether the relative path ``rel`` is one this command wrote (or may add)."""
        return rel in self.files or any(
            fnmatch.fnmatchcase(rel, p) and rel.count("/") == p.count("/")  # '*' within a name
            for p in self.patterns
        )


def read_marker(folder: str | os.PathLike) -> Marker | None:
    """The marker of ``folder``; None if it has none or it is not a readable marker."""
    path = Path(folder) / MARKER
    try:
        if not path.is_file() or path.is_symlink() or path.stat().st_size > _MAX_BYTES:
            return None
        data = json.loads(path.read_text(encoding="utf-8"))
        return Marker(
            command=data["command"],
            files=tuple(data.get("files", ())),
            patterns=tuple(data.get("patterns", ())),
        )
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _entries(folder: Path) -> list[tuple[str, bool]]:
    """(relative path, is a folder) of everything under ``folder``, sorted; symlinks are
    entries of their own (never followed)."""
    found = []
    for root, dirs, files in os.walk(folder, followlinks=False):
        base = Path(root).relative_to(folder)
        for d in dirs:
            p = Path(root, d)
            found.append(((base / d).as_posix(), not p.is_symlink()))
        found += [((base / f).as_posix(), False) for f in files]
    return sorted(found)


def files_under(folder: str | os.PathLike) -> list[str]:
    """Every file (and symlink) and empty folder under ``folder``, relative and
    '/'-separated, but the marker."""
    root = Path(folder)
    return [
        r
        for r, is_dir in _entries(root)
        if r != MARKER and (not is_dir or not any((root / r).iterdir()))
    ]


def write_marker(
    folder: str | os.PathLike,
    command: str,
    files: Iterable[str] | None = None,
    patterns: Sequence[str] = (),
) -> Path:
    """Write ``folder``'s marker atomically: ``files`` (None: every file now under it)."""
    listed = files_under(folder) if files is None else sorted(set(files))
    marker = Marker(command, tuple(listed), tuple(patterns))
    text = json.dumps(
        {"command": marker.command, "files": list(marker.files), "patterns": list(marker.patterns)},
        indent=1,
    )
    return write_text(Path(folder) / MARKER, text + "\n")


def foreign_entry(folder: str | os.PathLike, command: str) -> str | None:
    """Why ``folder`` is not ``command``'s to replace: None if it is missing, empty or was
    made by ``command`` and holds only what that wrote; else a phrase naming the entry."""
    root = Path(folder)
    if not root.is_dir():
        return None
    try:
        top = sorted(os.listdir(root))  # no walk of a folder that is not ours (--out ~)
    except OSError as e:
        return f"cannot be read ({e.strerror or e})"
    if not top:
        return None
    marker = read_marker(root)
    if marker is None:
        theirs = [r for r in top if r != MARKER and TEMP_MARK not in r]
        if not theirs:  # only an unreadable marker (and temp files)
            return f"holds an unreadable {MARKER}"
        return f"holds {theirs[0]!r} and no mjtraction marker ({MARKER})"
    entries = _entries(root)
    if marker.command != command:
        return f"was made by 'mjtraction {marker.command}', not '{command}'"
    parents = {p.as_posix() for f in marker.files for p in Path(f).parents}
    for rel, is_dir in entries:
        if rel == MARKER or TEMP_MARK in Path(rel).name:
            continue
        if is_dir and rel in parents:
            continue
        if is_dir and marker.holds(rel):
            continue  # an (empty) folder of ours or in the place of a file of ours: what is
            # inside it, if anything, is judged entry by entry
        if not is_dir and marker.holds(rel):
            continue
        kind = "folder" if is_dir else "file"
        return f"holds the {kind} {rel!r}, which 'mjtraction {command}' did not write"
    return None


def check_ours(folder: str | os.PathLike, command: str, what: str = "--out") -> None:
    """ValueError (one line naming ``folder`` and the foreign entry) unless ``command`` may
    replace or fill ``folder`` (:func:`foreign_entry`)."""
    why = foreign_entry(folder, command)
    if why is not None:
        raise ValueError(
            f"{what} {os.fspath(folder)!r} {why}; it is not this command's to replace: "
            "name a new or empty folder"
        )
