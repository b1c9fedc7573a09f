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

#: A user's key or name longer than this is shortened where a message shows it.
SHOWN_MAX = 80
#: A message longer than this is cut where the command line prints it.
MESSAGE_MAX = 1000


def quoted(text: str) -> str:
    """A user's key or name in quotes as Python writes it (a line break or an escape
    sequence then neither breaks the line nor reaches the terminal), shortened."""
    return repr(text if len(text) <= SHOWN_MAX else text[: SHOWN_MAX - 1] + "…")


def shown(text: str) -> str:
    """A user's key or name as a message shows it: as is when printable and short, else
    `quoted`."""
    return text if text.isprintable() and len(text) <= SHOWN_MAX else quoted(text)


def one_line(message: str) -> str:
    """A message as one line of printable text: every other character escaped as Python
    writes it (`\\n`, `\\x1b`), the whole cut at `MESSAGE_MAX` characters."""
    text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in message.strip())
    return text if len(text) <= MESSAGE_MAX else text[: MESSAGE_MAX - 1] + "…"


def read_toml(path: str | os.PathLike[str], what: str) -> dict[str, Any]:
    """The table of the TOML file `path`; a file that cannot be read or parsed is a
    `ConfigError` naming it as `what` (e.g. "sweep file")."""
    try:
        return tomllib.loads(Path(path).read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {path}: {exc.strerror or exc}") from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{what} {path} is not valid TOML: {exc}") from exc
    except RecursionError:
        raise ConfigError(f"{what} {path} is not valid TOML: tables or arrays nest too deeply") from None


class DamagedTable(InvalidInput):
    """A result table that is not what its schema says (columns, types, ranges, rows):
    damaged or foreign; it is recomputed, never used."""
