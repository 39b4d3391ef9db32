"""The resume store: a folder of finished chunks, each verified before it is reused.

Layout (format :data:`STORE_FORMAT`)::

    DIR/.mjtraction.json     the marker: made by 'sweep --store', holds manifest.json and
                             chunk-*.npz (:mod:`mjtraction.files.marker`)
    DIR/manifest.json        {"format", "fingerprint" of the whole sweep, engine, grid, ...}
    DIR/chunk-NNNNN.npz      outcome, reason + metric arrays of chunk NNNNN; "key": the
                             fingerprint of that chunk's own cases (:func:`chunk_key`);
                             "versions": the mjtraction, MuJoCo and numba that computed it
                             (:func:`build_versions`, JSON); "checksum": sha256 of all that
                             (:func:`chunk_checksum`)

A chunk is reused only if its file reads whole, holds the key of the cases it is asked
for, arrays of the right length and kind, the checksum of its content and the versions of
this build; anything else (a truncated or empty file, a missing array, a folder, a FIFO or a
device, which are refused unread, a chunk of another grid, a chunk changed after it was saved,
one from another build) is logged (one line naming the chunk and why) and recomputed. Only a
missing or empty folder, or one this command made holding nothing else, is used as a store: a
folder with anything of a user's in it is refused, never written into. The manifest keeps two
sweeps out of one folder (their chunk files would overwrite each other); without it (deleted,
unreadable) the chunks still prove what they hold, so it is rewritten with a warning. Every
write is whole or not at all (:mod:`mjtraction.files.atomic`).
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import logging
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mjtraction import __version__
from mjtraction.case import Case
from mjtraction.files.atomic import TEMP_MARK, atomic_path, write_text
from mjtraction.files.inputfile import open_input, read_input
from mjtraction.files.marker import check_ours, read_marker, write_marker
from mjtraction.studies.sweep.results import METRICS, OUTCOMES

__all__ = [
    "STORE_COMMAND",
    "STORE_FORMAT",
    "ChunkStore",
    "build_versions",
    "chunk_checksum",
    "chunk_key",
    "sweep_fingerprint",
]

log = logging.getLogger(__name__)

STORE_FORMAT = 2
# the largest files read back (a FIFO, a device or a folder in their place is refused unread)
MANIFEST_BYTES = 64 * 2**20  # [bytes] the manifest: the grid's axes, up to 10^6 values
CHUNK_BYTES, CASE_BYTES = 2**20, 4096  # [bytes] a chunk: its zip and key, + per case
STORE_COMMAND = "sweep --store"  # the marker's command
_CONTENT = ("manifest.json",)
_PATTERNS = ("chunk-*.npz",)


def _dist_version(name: str) -> str:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return "absent"


def build_versions() -> dict[str, str]:
    """The versions whose change may change a chunk: mjtraction (``__version__``), MuJoCo
    and numba (as installed; 'absent' where not)."""
    return {
        "mjtraction": __version__,
        "mujoco": _dist_version("mujoco"),
        "numba": _dist_version("numba"),
    }


def chunk_checksum(key: str, versions: str, arrays: Mapping[str, NDArray]) -> str:
    """sha256 of a chunk's key, versions (JSON text) and arrays (names, dtypes, shapes,
    bytes), in the order "outcome", "reason", then :data:`METRICS`."""
    h = hashlib.sha256()
    h.update(repr((key, versions)).encode())
    for k in ("outcome", "reason", *METRICS):
        a = np.ascontiguousarray(arrays[k])
        h.update(repr((k, a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _options_key(options: Mapping[str, Any]) -> list[tuple[str, str]]:
    # nthread changes no result (a Batch is bit-identical at any thread count)
    return sorted((k, repr(v)) for k, v in options.items() if k != "nthread")


def sweep_fingerprint(
    base: Case,
    axes: Sequence[tuple[str, Sequence[float]]],
    engine: str,
    options: Mapping[str, Any],
    window: float,
    tol: float,
    chunk_size: int,
) -> str:
    """sha256 of everything that defines a sweep's results and its chunking."""
    grid = [(n, [float(v).hex() for v in vals]) for n, vals in axes]
    text = repr((STORE_FORMAT, repr(base), grid, engine, _options_key(options), window, tol))
    return hashlib.sha256(f"{text}|{chunk_size}".encode()).hexdigest()


def chunk_key(
    base: Case,
    names: Sequence[str],
    start: int,
    values: NDArray,
    engine: str,
    options: Mapping[str, Any],
    window: float,
    tol: float,
) -> str:
    """sha256 of one chunk's own cases (base case, parameter names, each case's values,
    its first case's index) and of how they are judged (engine, options, criterion)."""
    rows = [[float(v).hex() for v in row] for row in np.asarray(values, dtype=float)]
    text = repr(
        (STORE_FORMAT, repr(base), tuple(names), start, rows, engine, _options_key(options))
    )
    return hashlib.sha256(f"{text}|{window!r}|{tol!r}".encode()).hexdigest()


def _writable(root: Path) -> None:
    try:
        # TEMP_MARK in the name: the package's own temp file (a leftover is no user's)
        fd, tmp = tempfile.mkstemp(dir=root, prefix=f".chunk-00000.npz{TEMP_MARK}", suffix=".npz")
    except OSError as e:
        raise ValueError(f"store {str(root)!r} is not writable: {e.strerror or e}") from None
    os.close(fd)
    os.unlink(tmp)


class ChunkStore:
    """The store folder ``root`` of the sweep with ``fingerprint``, checked up front.

    Raises ValueError if root is a file, cannot be created or written, is a non-empty folder
    this command did not make or holds anything it did not write (:func:`mjtraction.files.marker.
    check_ours`: a user's folder is never written into), or holds another sweep (its
    manifest has another fingerprint).
    """

    def __init__(self, root: str | os.PathLike, fingerprint: str, meta: Mapping[str, Any]):
        self.root = Path(root)
        self.rejected: list[int] = []  # chunks found in the store but not reusable
        self.versions = json.dumps(build_versions(), sort_keys=True)
        if self.root.exists() and not self.root.is_dir():
            raise ValueError(f"store {str(self.root)!r} is a file, not a folder")
        check_ours(self.root, STORE_COMMAND, "store")
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise ValueError(f"store {str(self.root)!r} cannot be created: {e}") from None
        _writable(self.root)
        if read_marker(self.root) is None:  # a new (or empty) store: ours from now on
            try:
                write_marker(self.root, STORE_COMMAND, _CONTENT, _PATTERNS)
            except OSError as e:
                raise ValueError(
                    f"store {str(self.root)!r}: cannot write its marker: {e}"
                ) from None
        manifest = self.root / "manifest.json"
        held = self._read_manifest(manifest)
        if held is not None and held != fingerprint:
            raise ValueError(
                f"store {self.root} holds chunks of a different sweep (other base case, "
                "grid, engine, options or chunk size); use a new folder or delete it"
            )
        if held is None:
            text = json.dumps(
                {"format": STORE_FORMAT, "fingerprint": fingerprint, **meta}, indent=1
            )
            try:
                write_text(manifest, text)
            except OSError as e:
                msg = f"store {str(self.root)!r}: cannot write {manifest.name}: {e}"
                raise ValueError(msg) from None

    def _read_manifest(self, manifest: Path) -> str | None:
        if not manifest.exists():
            if any(self.root.glob("chunk-*.npz")):
                log.warning(
                    "store %s has chunk files but no manifest.json: each chunk is checked "
                    "against its own cases before it is reused; writing a new manifest",
                    self.root,
                )
            return None
        try:
            data = json.loads(read_input(manifest, limit=MANIFEST_BYTES, what="manifest"))
            held = data["fingerprint"]
            if data.get("format") != STORE_FORMAT or not isinstance(held, str):
                raise ValueError(f"store format {data.get('format')!r}, expected {STORE_FORMAT}")
        except (OSError, ValueError, KeyError, TypeError) as e:
            log.warning(
                "store %s: manifest.json is unreadable (%s: %s); rewriting it, and each "
                "chunk is checked against its own cases before it is reused",
                self.root,
                type(e).__name__,
                e,
            )
            return None
        return held

    def path(self, index: int) -> Path:
        return self.root / f"chunk-{index:05d}.npz"

    def load(self, index: int, key: str, n: int) -> dict[str, NDArray] | None:
        """Chunk ``index`` if the store holds it whole, for the cases ``key``, n of them."""
        path = self.path(index)
        if not os.path.lexists(path):
            return None
        try:
            if path.is_dir():
                raise ValueError("it is a folder")
            limit = CHUNK_BYTES + CASE_BYTES * n  # a FIFO or a device is refused unread
            with (
                open_input(path, limit=limit, what="chunk") as fh,
                np.load(fh, allow_pickle=False) as z,
            ):
                data = {k: z[k] for k in z.files}
            if "key" not in data:
                raise ValueError("it has no key")
            held = str(data.pop("key"))
            if held != key:
                log.warning(
                    "store: %s holds other cases than chunk %d of this sweep (a foreign or "
                    "swapped chunk): recomputing it",
                    path,
                    index,
                )
                self.rejected.append(index)
                return None
            for k in ("outcome", "reason", *METRICS):
                if k not in data:
                    raise ValueError(f"it has no {k!r} array")
                if data[k].shape != (n,):
                    raise ValueError(f"its {k!r} has shape {data[k].shape}, expected ({n},)")
            if "checksum" not in data or "versions" not in data:
                raise ValueError("it has no checksum or versions (an older mjtraction's chunk)")
            versions = str(data["versions"])
            if str(data["checksum"]) != chunk_checksum(held, versions, data):
                why = "its content does not match its checksum (changed after it was saved)"
                self._reject(index, why)
                return None
            if versions != self.versions:
                why = f"it was computed by {_said(versions)}, this is {_said(self.versions)}"
                self._reject(index, why)
                return None
            if not np.isin(data["outcome"].astype(str), OUTCOMES).all():
                raise ValueError("it has unknown outcomes")
        except Exception as e:  # any unreadable file is a missing chunk, said so
            log.warning("store: %s is unreadable (%s): recomputing chunk %d", path, e, index)
            self.rejected.append(index)
            return None
        return {
            "outcome": data["outcome"].astype(str),
            "reason": data["reason"].astype(str),  # why each failed case failed ('' otherwise)
            **{k: data[k] for k in METRICS},
        }

    def _reject(self, index: int, why: str) -> None:
        log.warning("store: %s: %s: recomputing chunk %d", self.path(index), why, index)
        self.rejected.append(index)

    def save(self, index: int, key: str, result: Mapping[str, NDArray]) -> None:
        """Write chunk ``index`` (with its key) whole or not at all; OSError on failure."""
        path = self.path(index)
        if path.is_dir() and not any(path.iterdir()):
            path.rmdir()  # an empty folder in a chunk's place (reported on load)
        # Any: savez's **kwds (no chunk array is named allow_pickle)
        arrays: dict[str, Any] = {k: np.asarray(result[k]) for k in ("outcome", *METRICS)}
        arrays["outcome"] = arrays["outcome"].astype(str)
        arrays["reason"] = np.asarray(result.get("reason", ()), dtype=str).reshape(-1)
        if arrays["reason"].shape != arrays["outcome"].shape:  # a result without reasons
            arrays["reason"] = np.full(arrays["outcome"].shape, "")
        checksum = chunk_checksum(key, self.versions, arrays)
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez(
                fh,
                key=np.array(key),
                versions=np.array(self.versions),
                checksum=np.array(checksum),
                **arrays,
            )


def _said(versions: str) -> str:
    """'mjtraction 0.2.0, mujoco 3.3.0, numba 0.61.0' of a chunk's versions (JSON text)."""
    try:
        held = json.loads(versions)
        return ", ".join(f"{k} {held[k]}" for k in sorted(held))
    except (ValueError, TypeError, AttributeError, KeyError):
        return repr(versions)
