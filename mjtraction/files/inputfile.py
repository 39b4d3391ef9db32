"""File inputs opened safely: a regular file of bounded size, or a one-line refusal.

A path given to read (a road table, a sweep store's chunk) could name a FIFO, whose open
blocks until a writer comes (forever), a device such as /dev/zero, which never ends, a
folder, or a file far larger than any such input. :func:`open_input` refuses each with a
ValueError naming the input and the path, before anything is read: it opens the path
without blocking (O_NONBLOCK: a FIFO's open returns at once), then checks the opened file
itself (fstat: what is checked is what is read, even if the path is replaced meanwhile).
"""

from __future__ import annotations

import os
import stat
from typing import BinaryIO

__all__ = ["check_input", "open_input", "read_input"]

_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def open_input(path: str | os.PathLike, *, limit: int, what: str) -> BinaryIO:
    """``path`` opened for binary reading, if it is a regular file of at most ``limit``
    bytes; else ValueError "<what> '<path>' is ..." (one line).

    limit: the largest size accepted [bytes]; what: the input's name in the message.
    """
    p = os.fspath(path)
    nonblock = getattr(os, "O_NONBLOCK", 0)  # absent on Windows, where FIFOs are not paths
    try:
        fd = os.open(p, os.O_RDONLY | nonblock | getattr(os, "O_CLOEXEC", 0))
    except OSError as e:
        raise ValueError(f"{what} {str(p)!r} cannot be read: {e.strerror}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = next((k for test, k in _KINDS if test(st.st_mode)), "not a plain file")
            raise ValueError(f"{what} {str(p)!r} is {kind}, not a regular file")
        if st.st_size > limit:
            raise ValueError(
                f"{what} {str(p)!r} is {st.st_size} bytes, over the limit of {limit} bytes"
            )
        if nonblock:
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def check_input(path: str | os.PathLike, *, limit: int, what: str) -> None:
    """:func:`open_input`'s checks alone, for a reader that takes a path (xarray, pandas)."""
    open_input(path, limit=limit, what=what).close()


def read_input(path: str | os.PathLike, *, limit: int, what: str) -> bytes:
    """The whole content of ``path`` checked by :func:`open_input`; a file that holds more
    than ``limit`` bytes when read (one whose size the system does not report, or that
    grew since) is refused the same way."""
    with open_input(path, limit=limit, what=what) as fh:
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise ValueError(f"{what} {str(os.fspath(path))!r} holds over {limit} bytes")
    return data
