"""Atomic file writes: a reader sees the old file or the whole new one, never a torn one.

Used for everything robolang saves for a user or for itself: programs (REPL ``SAVE``),
recordings (``robolang run --save``) and trajectory-cache entries.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import BinaryIO, Callable


def atomic_write(path, write: Callable[[BinaryIO], None]) -> None:
    """Write a file through ``write(fh)`` atomically.

    The data goes to a temporary file in the same directory, is flushed and fsynced,
    gets the permission bits of the file it replaces (or the umask's defaults), and is
    renamed over ``path`` with :func:`os.replace` (atomic on POSIX and Windows). On any
    failure the temporary file is removed and the exception propagates (``OSError`` for
    file-system problems); ``path`` is then untouched.

    Parameters
    ----------
    path : str or Path
        The file to write; its directory must exist.
    write : callable(BinaryIO)
        Writes the whole content to the open binary file it is given.
    """
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        try:
            os.chmod(tmp, path.stat().st_mode & 0o7777)
        except FileNotFoundError:
            os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
