"""Write outputs under a temporary name and rename them into place, so no partial file survives.

Where an output path already exists and is not a regular file:

- a symbolic link is written through: its target is replaced (atomically) and the link kept;
- a character device or a FIFO (``/dev/null``, ``/dev/stdout``, a named pipe) receives the
  finished content, written once the whole output exists (a device cannot be renamed onto);
- a directory, a block device or a socket is refused with an :class:`OutputError`.

A path that cannot be written (a read-only file system, a missing permission, a parent that is a
regular file, a full disk) is an :class:`OutputError` naming the path, never a traceback, and
leaves nothing behind. Temporary files carry the host and the process id of their writer, so
the temporary files of an interrupted (killed) writer are removed by the next write to the
same path.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import socket
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from placebench.errors import InputError

_NO_SPACE = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG}


class OutputError(InputError):
    """An output path that cannot be written; the message names the path and the reason."""


def _host() -> str:
    return socket.gethostname().replace(".", "_") or "host"


def _temporary_prefix(path: Path) -> str:
    return f".{path.name}.{_host()}-{os.getpid()}."


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_temporaries(path: str | Path) -> list[Path]:
    """Remove the temporary files that killed writers of ``path`` on this host left beside it.

    A temporary file is stale when its name says it was made on this host by a process that no
    longer runs. Returns the files removed.
    """
    path = Path(path)
    host = _host()
    removed = []
    try:
        candidates = list(path.parent.glob(f".{path.name}.{host}-*.tmp{path.suffix}"))
    except OSError:
        return removed
    for candidate in candidates:
        owner = candidate.name[len(f".{path.name}.{host}-"):].split(".", 1)[0]
        if owner.isdigit() and int(owner) != os.getpid() and not _alive(int(owner)):
            with contextlib.suppress(OSError):
                candidate.unlink()
                removed.append(candidate)
    return removed


def _destination(path: Path) -> tuple[Path, bool]:
    """Where the content of ``path`` goes, and whether that is a special file written in place."""
    target = Path(os.path.realpath(path)) if path.is_symlink() else path
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as exc:
        raise _unwritable(path, exc) from exc
    if mode is None or stat.S_ISREG(mode):
        return target, False
    if stat.S_ISCHR(mode) or stat.S_ISFIFO(mode):
        return target, True
    kind = "a directory" if stat.S_ISDIR(mode) else "a block device" if stat.S_ISBLK(mode) else "a socket" \
        if stat.S_ISSOCK(mode) else "not a regular file"
    raise OutputError(path, f"is {kind}; give the path of a file to write")


def _unwritable(path: Path, exc: OSError) -> OutputError:
    reason = exc.strerror or str(exc)
    if exc.errno == errno.ENOTDIR or (exc.errno == errno.EEXIST and not path.parent.is_dir()):
        reason = "a part of its folder path is a regular file, not a folder"
    return OutputError(path, f"cannot be written: {reason}")


def _no_space(exc: BaseException) -> bool:
    """True for a write that failed because the device is full (any library's OSError)."""
    return isinstance(exc, OSError) and (exc.errno in _NO_SPACE or "No space left on device" in str(exc))


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path for the content of ``path``; on success it is moved to ``path``.

    On any exception the temporary file is removed and ``path`` is left untouched; a failure to
    write (see the module doc) is an :class:`OutputError`. The suffix of ``path`` is kept, so
    libraries that infer a format from it still work. The file gets the permissions of a newly
    created one (0666 less the umask), not mkstemp's 0600.
    """
    path = Path(path)
    target, special = _destination(path)
    try:
        if special:
            folder = Path(tempfile.mkdtemp(prefix="placebench-output-"))
        else:
            target.parent.mkdir(parents=True, exist_ok=True)
            remove_stale_temporaries(target)
            folder = target.parent
        fd, tmp_name = tempfile.mkstemp(prefix=_temporary_prefix(target), suffix=f".tmp{target.suffix}", dir=folder)
        os.close(fd)
    except OSError as exc:
        raise _unwritable(path, exc) from exc
    tmp = Path(tmp_name)
    try:
        try:
            yield tmp
        except BaseException as exc:
            tmp.unlink(missing_ok=True)
            if _no_space(exc):
                raise _unwritable(path, exc) from exc
            raise
        try:
            if special:
                with open(tmp, "rb") as source, open(target, "wb") as sink:
                    shutil.copyfileobj(source, sink)
            else:
                os.chmod(tmp, 0o666 & ~_umask())
                os.replace(tmp, target)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise _unwritable(path, exc) from exc
    finally:
        if special:
            shutil.rmtree(folder, ignore_errors=True)


def _umask() -> int:
    current = os.umask(0)
    os.umask(current)
    return current


def write_text(text: str, path: str | Path) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_bytes(data: bytes, path: str | Path) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_json(obj: Any, path: str | Path) -> None:
    """Write ``obj`` as canonical JSON (sorted keys, 2-space indent, trailing newline) atomically."""
    write_text(json.dumps(obj, indent=2, sort_keys=True, allow_nan=True) + "\n", path)
