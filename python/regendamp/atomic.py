"""Files that appear whole: temporary files beside their target, with the mode `open()`
would give, renamed onto it; the checksum every manifest and reader compares; and how a
reader opens what a folder holds (only regular files, never blocking, with a size bound) and
tells what a path is (a regular file, a real folder, the bytes a manifest records)."""

from __future__ import annotations

import errno
import hashlib
import os
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, BinaryIO

#: The largest manifest or journal a reader reads (ours are some kilobytes): a huge file
#: named `*.json` is refused, not read into memory.
MAX_JSON_BYTES = 64 << 20


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: Mode of result files: what `open()` would give (temporary files start at 0600).
FILE_MODE = 0o666 & ~_umask()


def temporary(target: Path) -> Path:
    """A new temporary file beside `target` (whose folder must exist: one removed under a
    run is not made again)."""
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    os.close(fd)
    os.chmod(tmp, FILE_MODE)
    return Path(tmp)


@contextmanager
def open_regular(
    path: Path, *, size: int | None = None, limit: int | None = None, follow: bool = False
) -> Iterator[BinaryIO]:
    """`path` opened for reading if it is a regular file (not a link, unless `follow`,
    nor a FIFO, device or socket) of `size` bytes exactly or at most `limit`; `OSError`
    otherwise. It never blocks: the name is checked with lstat (stat if `follow`) before
    it is opened, and opened without following a link and without waiting for a writer
    (a FIFO put there meanwhile), then checked again on what was opened."""
    st = os.stat(path) if follow else os.lstat(path)
    if not stat.S_ISREG(st.st_mode):
        raise OSError(errno.EINVAL, "not a regular file", str(path))
    nofollow = 0 if follow else getattr(os, "O_NOFOLLOW", 0)
    flags = os.O_RDONLY | os.O_NONBLOCK | nofollow | getattr(os, "O_NOCTTY", 0)
    fd = os.open(path, flags)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise OSError(errno.EINVAL, "not a regular file", str(path))
        if size is not None and st.st_size != size:
            raise OSError(errno.EINVAL, f"{st.st_size} bytes, not the {size} recorded", str(path))
        if limit is not None and st.st_size > limit:
            raise OSError(errno.EFBIG, f"{st.st_size} bytes, more than the {limit} a reader takes", str(path))
        os.set_blocking(fd, True)  # a regular file: reads never wait anyway
        f = os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise
    with f:
        yield f


def read_regular(path: Path, limit: int = MAX_JSON_BYTES, follow: bool = False) -> bytes:
    """The content of `path`, a regular file of at most `limit` bytes (`open_regular`);
    a file that grows past `limit` while it is read is refused too."""
    with open_regular(path, limit=limit, follow=follow) as f:
        data = f.read(limit + 1)
    if len(data) > limit:
        raise OSError(errno.EFBIG, f"more than the {limit} bytes a reader takes", str(path))
    return data


def read_bounded(path: Path | str, limit: int) -> bytes:
    """At most `limit` bytes of a file a user names (a regular file, or a pipe such as a
    shell's `<(…)`); `OSError` for more: a huge file or an endless device (/dev/zero) is
    refused, not read into memory."""
    with open(path, "rb") as f:
        data = f.read(limit + 1)
    if len(data) > limit:
        raise OSError(errno.EFBIG, f"more than the {limit} bytes a reader takes", str(path))
    return data


def sha256(path: Path, size: int | None = None) -> str:
    """The checksum of `path`, a regular file (of `size` bytes exactly, when given: a
    reader checks the size a manifest records before hashing a huge file)."""
    h = hashlib.sha256()
    with open_regular(path, size=size) as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def is_real_folder(path: Path) -> bool:
    """Whether `path` is a folder itself, not a link to one."""
    try:
        return stat.S_ISDIR(os.lstat(path).st_mode)
    except OSError:
        return False


def is_regular(path: Path) -> bool:
    """Whether `path` is a regular file itself, not a link to one."""
    try:
        return stat.S_ISREG(os.lstat(path).st_mode)
    except OSError:
        return False


def matches(path: Path, info: Any) -> bool:
    """Whether `path` is a regular file with the size and checksum a manifest records for
    it (`info`; the size is compared first, so a huge file is not hashed). A reader does
    not hold the lock: a file a writer removes meanwhile is simply no match."""
    if not (isinstance(info, dict) and isinstance(info.get("bytes"), int) and isinstance(info.get("sha256"), str)):
        return False
    try:
        return bool(info["sha256"] == sha256(path, size=info["bytes"]))
    except OSError:
        return False
