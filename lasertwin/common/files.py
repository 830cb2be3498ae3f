"""Files at the edges of the program.

Atomic writes (a result file is either complete or absent, never half-written), and the checks
made on every path a user gives before any work starts: :func:`read_text_file` for an input
file (a regular file, at most a size cap, UTF-8 text) and :func:`check_output_dir` for an
output folder (a directory or creatable as one, writable, a name the file system accepts).
Both raise :class:`ParameterError` naming the parameter, the path and what is allowed, and
write nothing.
"""

from __future__ import annotations

import errno
import json
import os
import stat
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np

from lasertwin.exceptions import ParameterError

__all__ = ["atomic_write", "write_json", "write_csv", "read_text_file", "check_output_dir", "check_output_file",
           "MAX_INPUT_BYTES"]

#: Size cap of an input (config) file [bytes]: a sweep or controller file is a few kB.
MAX_INPUT_BYTES = 1 << 20


def atomic_write(path: str | os.PathLike, write: Callable[[str], None]) -> Path:
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, then rename it into place."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; results are ordinary files
    try:
        write(tmp)
        os.replace(tmp, target)
    except OSError as err:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if err.filename in (None, tmp):  # name the result file, not its temporary (a full disk)
            raise OSError(err.errno, err.strerror, str(target)) from None
        raise
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return target


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def write_json(path: str | os.PathLike, data: Any) -> Path:
    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2, default=_default, allow_nan=True)
            fh.write("\n")

    return atomic_write(path, write)


def write_csv(path: str | os.PathLike, columns: dict[str, np.ndarray]) -> Path:
    names = list(columns)
    table = np.column_stack([np.asarray(columns[c], dtype=float) for c in names])

    def write(tmp: str) -> None:
        np.savetxt(tmp, table, delimiter=",", header=",".join(names), comments="", fmt="%.9g")

    return atomic_write(path, write)


def read_text_file(path: str | os.PathLike, name: str = "config", max_bytes: int = MAX_INPUT_BYTES,
                   what: str = "a UTF-8 text file") -> str:
    """The text of the input file ``path``: a regular file (not a directory, device or pipe) of
    at most ``max_bytes`` bytes, UTF-8 without NUL bytes; ParameterError naming ``name`` if not.
    Never reads more than ``max_bytes + 1`` bytes (``/dev/zero`` is refused before a read)."""
    text_path = os.fspath(path)
    allowed = f"{what} of at most {max_bytes} bytes"
    try:
        st = os.stat(text_path)
    except FileNotFoundError:
        raise ParameterError(name, text_path, allowed, "no such file") from None
    except NotADirectoryError:
        raise ParameterError(name, text_path, allowed, "a part of the path is a file, not a folder") from None
    except OSError as err:
        raise ParameterError(name, text_path, allowed, err.strerror or str(err)) from None
    if stat.S_ISDIR(st.st_mode):
        raise ParameterError(name, text_path, allowed, "it is a directory")
    if not stat.S_ISREG(st.st_mode):
        raise ParameterError(name, text_path, allowed, "not a regular file (a device, pipe or socket)")
    if st.st_size > max_bytes:
        raise ParameterError(name, text_path, allowed, f"it has {st.st_size} bytes")
    try:
        with open(text_path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as err:
        raise ParameterError(name, text_path, allowed, err.strerror or str(err)) from None
    if len(data) > max_bytes:
        raise ParameterError(name, text_path, allowed, "it grew past the cap while being read")
    if b"\0" in data:
        raise ParameterError(name, text_path, allowed, f"binary: a NUL byte at offset {data.index(bytes(1))}")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ParameterError(name, text_path, allowed, f"not UTF-8: byte 0x{data[err.start]:02x} at offset {err.start}") from None


def check_output_dir(path: str | os.PathLike, name: str = "out") -> Path:
    """Check, without writing anything, that ``path`` is a directory or can be created as one
    and that it is writable; ParameterError naming ``name`` if not: an existing file, a file
    where a parent folder should be, a name longer than the file system takes, no write
    permission, a read-only file system.  Returns ``path`` as a Path."""
    text_path = os.fspath(path)
    allowed = "a writable directory (or a path where one can be created)"
    if not isinstance(text_path, str) or not text_path or "\0" in text_path:
        raise ParameterError(name, text_path, allowed, "an empty path or one with a NUL byte")
    target = Path(text_path)
    absolute = Path(os.path.abspath(text_path))
    limit = _pathconf("/", "PC_PATH_MAX", 4096)
    if len(os.fsencode(str(absolute))) >= limit:
        raise ParameterError(name, _clip(text_path), allowed, f"the path is longer than the system's {limit} bytes")
    existing = absolute
    missing: list[str] = []
    while True:
        try:
            st = os.stat(existing)
            break
        except FileNotFoundError:
            missing.append(existing.name)
            existing = existing.parent
        except NotADirectoryError:
            missing.append(existing.name)
            existing = existing.parent
        except OSError as err:
            if err.errno == errno.ENAMETOOLONG:
                raise ParameterError(name, _clip(text_path), allowed, "a name in the path is too long") from None
            raise ParameterError(name, _clip(text_path), allowed, err.strerror or str(err)) from None
    if not stat.S_ISDIR(st.st_mode):
        where = "it is an existing file" if not missing else f"{existing} is a file, not a folder"
        raise ParameterError(name, _clip(text_path), allowed, where)
    name_max = _pathconf(existing, "PC_NAME_MAX", 255)
    for part in missing:
        if len(os.fsencode(part)) > name_max:
            raise ParameterError(name, _clip(text_path), allowed,
                                 f"the name {_clip(part, 40)!r} is longer than the file system's {name_max} bytes")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ParameterError(name, _clip(text_path), allowed, f"no permission to write in {existing}")
    try:
        if os.statvfs(existing).f_flag & os.ST_RDONLY:
            raise ParameterError(name, _clip(text_path), allowed, f"{existing} is on a read-only file system")
    except (OSError, AttributeError):  # pragma: no cover - no statvfs: the write itself will tell
        pass
    return target


def check_output_file(path: str | os.PathLike, name: str = "out") -> Path:
    """Check, without writing anything, that ``path`` can take an output file: absent, or a
    regular file (never a directory, a device node such as ``/dev/null``, a FIFO or a socket,
    which a write would block on or lose), in a folder :func:`check_output_dir` accepts;
    ParameterError naming ``name`` if not.  Returns ``path`` as a Path."""
    text_path = os.fspath(path)
    allowed = "a regular file (or a path where one can be created)"
    if not isinstance(text_path, str) or not text_path or "\0" in text_path:
        raise ParameterError(name, text_path, allowed, "an empty path or one with a NUL byte")
    try:
        st = os.stat(text_path)
    except FileNotFoundError:
        st = None
    except OSError as err:
        if err.errno not in (errno.ENOTDIR, errno.ENAMETOOLONG):
            raise ParameterError(name, _clip(text_path), allowed, err.strerror or str(err)) from None
        st = None
    if st is not None and stat.S_ISDIR(st.st_mode):
        raise ParameterError(name, _clip(text_path), allowed, "it is a directory")
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise ParameterError(name, _clip(text_path), allowed, "not a regular file (a device, FIFO or socket)")
    parent = os.path.dirname(os.path.abspath(text_path))
    check_output_dir(parent, name)
    return Path(text_path)


def _pathconf(path: str | os.PathLike, key: str, default: int) -> int:
    try:
        return int(os.pathconf(path, key))
    except (OSError, ValueError, AttributeError):  # pragma: no cover - not POSIX
        return default


def _clip(text: str, n: int = 120) -> str:
    return text if len(text) <= n else text[: n - 3] + "..."
