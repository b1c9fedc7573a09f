"""Exception hierarchy, created by the compiled extension and re-exported here. Every
error regendamp raises on purpose derives from `RegenError`; classes for bad input also
derive from `ValueError`, so generic handlers still work.

- `RegenError(Exception)`: the root.
- `InvalidParameter(RegenError, ValueError)`: a parameter out of its range.
- `InvalidInput(RegenError, ValueError)`: inconsistent inputs (lengths, files, sizes).
- `ConfigError(RegenError, ValueError)`: a malformed set-up; the message starts with the
  field's dotted path.
- `NonFiniteError(RegenError, ArithmeticError)`: NaN or infinity where a number was needed.
- `Cancelled(RegenError)`: a long run was interrupted; finished work was kept.
- `DamagedTable(InvalidInput)`: a result table that fails its schema (recomputed, never used).
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path
from typing import Any

from ._core import Cancelled, ConfigError, InvalidInput, InvalidParameter, NonFiniteError, RegenError

__all__ = [
    "Cancelled",
    "ConfigError",
    "DamagedTable",
    "InvalidInput",
    "InvalidParameter",
    "NonFiniteError",
    "RegenError",
]


def read_toml(path: str | os.PathLike[str], what: str) -> dict[str, Any]:
    """The table of the TOML file `path`; a file that cannot be read or parsed is a
    `ConfigError` naming it as `what` (e.g. "sweep file")."""
    try:
        return tomllib.loads(Path(path).read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {path}: {exc.strerror or exc}") from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{what} {path} is not valid TOML: {exc}") from exc


class DamagedTable(InvalidInput):
    """A result table that is not what its schema says (columns, types, ranges, rows):
    damaged or foreign; it is recomputed, never used."""
