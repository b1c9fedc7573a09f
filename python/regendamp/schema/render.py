"""Tables and user text as Markdown (report.md, robustness.md, energy.md, sweep.md): one
table renderer, and the escaping that keeps a user's name (a perturbation, a cost
variant, a swept string) from turning into emphasis, a link or HTML."""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Collection

import numpy as np
import pandas as pd

# Characters that can open Markdown (CommonMark and GitHub's tables) or HTML markup.
_SPECIAL = re.compile(r"([\\`*\[\]<>~|])")
# `_` opens emphasis only where it does not sit between two letters or digits.
_LONE_UNDERSCORE = re.compile(r"(?<![^\W_])_|_(?![^\W_])")
# `&` starts a character reference only when a name or number and `;` follow.
_ENTITY = re.compile(r"&(?=#?\w+;)")


def markdown_text(text: str) -> str:
    """`text` as Markdown that renders as exactly that text."""
    text = _SPECIAL.sub(r"\\\1", text)
    text = _LONE_UNDERSCORE.sub(r"\\_", text)
    return _ENTITY.sub("&amp;", text)


def number(x: float, digits: int = 3) -> str:
    """A table's number: `digits` decimals, small ones in exponent form, `—` if missing."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return f"{x:.{digits}f}" if abs(x) >= 10 ** (-digits) or x == 0 else f"{x:.2e}"


def markdown_table(
    df: pd.DataFrame,
    digits: int = 3,
    fmt: Callable[[float], str] | None = None,
    escape: Collection[str] = (),
) -> str:
    """`df` as a Markdown table: floats by `fmt` (default `number(v, digits)`), anything
    else as it is (the files' own text may be Markdown, `**fails**`), but for the columns
    named in `escape`, which hold a user's names and go through `markdown_text`."""
    show = fmt or (lambda v: number(v, digits))
    lines = ["| " + " | ".join(str(c) for c in df.columns) + " |", "|" + "---|" * len(df.columns)]
    user = [c in escape for c in df.columns]
    for _, row in df.iterrows():  # a row of numbers only comes as floats, as the report always showed it
        cells = [
            show(float(v)) if isinstance(v, float | np.floating) else markdown_text(str(v)) if esc else str(v)
            for v, esc in zip(row, user, strict=True)
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
