"""Program files for LOAD and SAVE: bounded reads, atomic writes."""

from __future__ import annotations

import os
from pathlib import Path

from ..atomic import atomic_write
from ..errors import InputError

#: largest program file LOAD reads (bytes)
MAX_PROGRAM_BYTES = 4 * 1024 * 1024
#: the extension SAVE and LOAD add to a name without one
EXTENSION = ".rob"


def program_path(name: str) -> Path:
    """The path a LOAD/SAVE name means: ``~`` expanded, ``.rob`` added when the name has
    no extension."""
    if not name or not name.strip():
        raise InputError('a file name is needed, e.g. SAVE "pick.rob"')
    path = Path(os.path.expanduser(name.strip()))
    if not path.suffix:
        path = path.with_suffix(EXTENSION)
    return path


def read_program(path: Path) -> str:
    """The text of a program file; :class:`InputError` when it is missing, a directory,
    too large or not UTF-8."""
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise InputError(f"no file {str(path)!r}") from None
    except OSError as exc:
        raise InputError(f"cannot read {str(path)!r}: {exc.strerror or exc}") from None
    if path.is_dir():
        raise InputError(f"{str(path)!r} is a directory, not a program file")
    if size > MAX_PROGRAM_BYTES:
        raise InputError(f"{str(path)!r} is {size} bytes; a program file may have at most "
                         f"{MAX_PROGRAM_BYTES}")
    from ..lang.parser import ProgramTextError, decode_program
    try:
        return decode_program(path.read_bytes(), str(path))
    except ProgramTextError as exc:          # FILE:LINE:COL: not UTF-8 text (byte 0xff)
        raise InputError(str(exc)) from None
    except OSError as exc:
        raise InputError(f"cannot read {str(path)!r}: {exc.strerror or exc}") from None


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so that the file is either the old one or the whole new
    one, never a half-written program: a temporary file in the same directory, flushed
    and fsync'ed, then :func:`os.replace` (atomic on POSIX and Windows). The temporary
    file is removed when anything fails; an existing file keeps its permission bits."""
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise InputError(f"cannot save to {str(path)!r}: no directory {str(directory)!r}")
    if path.is_dir():
        raise InputError(f"cannot save to {str(path)!r}: it is a directory")
    try:
        atomic_write(path, lambda fh: fh.write(text.encode("utf-8")))
    except OSError as exc:
        raise InputError(f"cannot save to {str(path)!r}: {exc.strerror or exc}") from None
