"""Files that appear whole: temporary files beside their target, with the mode `open()`
would give, renamed onto it; and the checksum every manifest and reader compares."""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path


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


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
