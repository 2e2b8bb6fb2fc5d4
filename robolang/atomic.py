"""Atomic file writes: a reader sees the old file or the whole new one, never a torn one.

Used for everything robolang saves for a user or for itself: programs (REPL ``SAVE``),
recordings (``robolang run --save``) and trajectory-cache entries.
"""

from __future__ import annotations

import errno
import os
import secrets
import tempfile
from pathlib import Path
from typing import BinaryIO, Callable


#: Errors of ``linkat`` through ``/proc/self/fd`` that mean "not possible here".
_NO_LINKAT = (errno.EPERM, errno.EACCES, errno.ENOENT, errno.EXDEV, errno.EOPNOTSUPP)


def atomic_write(path, write: Callable[[BinaryIO], None], *,
                 follow_symlinks: bool = True) -> None:
    """Write a file through ``write(fh)`` atomically.

    The data goes to a temporary file in the destination's directory, is flushed and
    fsynced, gets the permission bits of the file it replaces (or the umask's defaults), and
    is renamed over the destination with :func:`os.replace` (atomic on POSIX and Windows).

    Where the system has them (Linux), the temporary file is created unnamed
    (``O_TMPFILE``) and given its name only once it is complete — directly the destination's
    when there is no file of that name yet, else a temporary name just before the rename: a
    process killed while it writes (even by SIGKILL) leaves no temporary file behind.
    Elsewhere a named temporary file (``.NAME.XXXX.tmp``) is removed on any exception. On any failure the exception
    propagates (``OSError`` for file-system problems) and the destination is untouched.

    Parameters
    ----------
    path : str or Path
        The file to write; its directory must exist.
    write : callable(BinaryIO)
        Writes the whole content to the open binary file it is given.
    follow_symlinks : bool
        When ``path`` is a symbolic link: True writes through to the file it points to
        (the link stays a link; a user's SAVE over a linked program updates the program);
        False replaces the link itself by the new file (the trajectory cache: a link planted
        in its directory never redirects a write).
    """
    path = Path(path)
    if follow_symlinks and path.is_symlink():
        path = Path(os.path.realpath(path))
    directory = path.parent if str(path.parent) else Path(".")
    try:
        mode = path.stat().st_mode & 0o7777
    except FileNotFoundError:
        mode = 0o666 & ~_umask()
    fd = _unnamed_temp(directory)
    if fd is not None and _write_unnamed(fd, path, directory, write, mode):
        return
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _unnamed_temp(directory: Path) -> int | None:
    """A file descriptor of an unnamed file in ``directory`` (``O_TMPFILE``), or None where
    the system or the file system has none (or ``/proc/self/fd`` is missing, which naming it
    needs)."""
    flag = getattr(os, "O_TMPFILE", None)
    if flag is None or not os.path.isdir("/proc/self/fd"):
        return None
    try:
        return os.open(directory, flag | os.O_WRONLY, 0o600)
    except OSError as exc:
        if exc.errno in (errno.EOPNOTSUPP, errno.EISDIR, errno.EINVAL, errno.ENOENT,
                         errno.ENOTSUP):
            if exc.errno == errno.ENOENT and not directory.is_dir():
                raise
            return None
        raise


def _write_unnamed(fd: int, path: Path, directory: Path, write, mode: int) -> bool:
    """Fill the unnamed file ``fd``, then link it at ``path`` when no file has that name,
    else under a fresh temporary name renamed over ``path`` (the only moment a temporary
    name exists). False (nothing written)
    when the system refuses to name an unnamed file (a sandbox without ``linkat`` through
    ``/proc``): the caller then uses a named temporary file."""
    tmp = None
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fchmod(fh.fileno(), mode)
            os.fsync(fh.fileno())
            # linkat(AT_SYMLINK_FOLLOW) names the unnamed file (os.link uses linkat only
            # with a directory descriptor)
            dfd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
            try:
                # no file of that name yet: name the file there directly (atomic, and no
                # moment at which a temporary name exists)
                try:
                    os.link(f"/proc/self/fd/{fh.fileno()}", path.name, dst_dir_fd=dfd,
                            follow_symlinks=True)
                    return True
                except FileExistsError:
                    pass
                except OSError as exc:
                    if exc.errno in _NO_LINKAT:
                        return False
                    raise
                for _ in range(8):
                    name = f".{path.name}.{secrets.token_hex(6)}.tmp"
                    try:
                        os.link(f"/proc/self/fd/{fh.fileno()}", name, dst_dir_fd=dfd,
                                follow_symlinks=True)
                    except FileExistsError:
                        continue
                    except OSError as exc:
                        if exc.errno in _NO_LINKAT:
                            return False
                        raise
                    tmp = directory / name
                    break
                else:  # pragma: no cover - eight random names taken
                    raise FileExistsError(f"no free temporary name in {directory}")
            finally:
                os.close(dfd)
        os.replace(tmp, path)
        tmp = None
        return True
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
