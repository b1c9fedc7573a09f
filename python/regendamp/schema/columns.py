"""The machinery of table schemas: a column (type, unit, meaning, physical range), a
table of columns that checks a DataFrame, and compact numbers for messages."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import DamagedTable

#: Ranges that depend on the set-up, resolved from the context a check is given.
#: `duration`: the movement's length, s; `horizon`: the pendulum's t_f, s.
Bound = float | str | None


@dataclass(frozen=True)
class Column:
    """One column: its type (`int`, `float`, `bool`, `str`), unit ("1" dimensionless, "—"
    a label or index), meaning and physical range `[lo, hi]` (a bound may name a context
    value such as `"duration"`); `nullable` lets a float be NaN (a text None);
    `choices` lists a text column's values."""

    name: str
    dtype: str
    unit: str
    meaning: str
    lo: Bound = None
    hi: Bound = None
    nullable: bool = False
    choices: tuple[str, ...] | None = None


@dataclass(frozen=True)
class Table:
    """A table's description, columns (in file order) and a note for the docs."""

    name: str
    description: str
    columns: tuple[Column, ...]
    note: str = ""
    #: A column block documented once but repeated per value (sweep fields, statuses).
    open_ended: bool = False

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.columns]

    def column(self, name: str) -> Column:
        for c in self.columns:
            if c.name == name:
                return c
        raise KeyError(f"{self.name} has no column {name!r}")

    def units(self) -> dict[str, str]:
        return {c.name: c.unit for c in self.columns}

    def empty(self) -> Any:
        """A DataFrame of these columns with no row, typed as the columns say (a study
        whose every task failed still writes its tables)."""
        import pandas as pd

        types = {"float": "float64", "int": "int64", "bool": "bool", "str": object}
        return pd.DataFrame({c.name: pd.Series(dtype=types[c.dtype]) for c in self.columns})

    def describe(self, df: Any, extra: Sequence[Column] = ()) -> Any:
        """`df` with the schema in its `attrs` (the frames the API returns carry it):
        `attrs["table"]` the table's name, `attrs["units"]` and `attrs["columns"]` the unit
        and the meaning of each of its columns that the schema defines (docs/columns.md)."""
        known = {c.name: c for c in (self.with_extra(extra) if extra else self.columns)}
        cols = [known[n] for n in df.columns if n in known]
        df.attrs = {
            "table": self.name,
            "units": {c.name: c.unit for c in cols},
            "columns": {c.name: c.meaning for c in cols},
        }
        return df

    def check(
        self,
        df: Any,
        *,
        rows: int | None = None,
        context: Mapping[str, float] | None = None,
        where: str | None = None,
        extra: Sequence[Column] = (),
    ) -> Any:
        """`df` with its columns in order and typed, or `DamagedTable` saying what is wrong
        (naming `where`, default the table's name). `extra` are columns known only at run
        time (a sweep's fields), placed where the schema says."""
        import numpy as np
        import pandas as pd

        place = where or self.name
        columns = list(self.columns) if not extra else self.with_extra(extra)
        expected = [c.name for c in columns]
        if list(df.columns) != expected:
            missing = [c for c in expected if c not in df.columns]
            unknown = [c for c in df.columns if c not in expected]
            detail = (
                f"lacks {', '.join(missing)}"
                if missing
                else f"has unknown column(s) {', '.join(map(str, unknown))}"
                if unknown
                else "has its columns out of order"
            )
            raise DamagedTable(f"{place} {detail}")
        if rows is not None and len(df) != rows:
            raise DamagedTable(f"{place} has {len(df)} rows; {rows} expected")
        ctx = dict(context or {})
        out = {}
        for c in columns:
            s = df[c.name]
            if c.dtype == "str":
                values = [v if isinstance(v, str) else None for v in s]
                if not c.nullable and any(v is None for v in values):
                    raise DamagedTable(f"{place}: column {c.name} has empty cells")
                if c.choices is not None:
                    bad = sorted({v for v in values if v is not None and v not in c.choices})
                    if bad:
                        raise DamagedTable(
                            f"{place}: column {c.name} holds {bad[0]!r}; expected one of {', '.join(c.choices)}"
                        )
                out[c.name] = pd.Series(values, index=df.index, dtype=object)
                continue
            if c.dtype == "bool":
                if pd.api.types.is_bool_dtype(s):
                    out[c.name] = s.astype(bool)
                    continue
                raise DamagedTable(f"{place}: column {c.name} must hold True/False")
            if not pd.api.types.is_numeric_dtype(s) or pd.api.types.is_bool_dtype(s):
                raise DamagedTable(f"{place}: column {c.name} must hold numbers")
            v = s.to_numpy(dtype=float)
            nan = np.isnan(v)
            if nan.any() and not c.nullable:
                raise DamagedTable(f"{place}: column {c.name} has empty or NaN cells")
            if c.dtype == "int":
                if nan.any() or not np.all(np.isfinite(v)) or not np.all(v == np.round(v)):
                    raise DamagedTable(f"{place}: column {c.name} must hold integers")
                out[c.name] = s.astype("int64")
            else:
                finite = v[~nan]
                if not np.all(np.isfinite(finite)):
                    raise DamagedTable(f"{place}: column {c.name} holds an infinite value")
                out[c.name] = s.astype("float64")
            lo, hi = _bound(c.lo, ctx), _bound(c.hi, ctx)
            ok = v[~nan]
            tol = 1e-9 * max(1.0, abs(lo or 0.0), abs(hi or 0.0))
            if lo is not None and ok.size and ok.min() < lo - tol:
                raise DamagedTable(
                    f"{place}: column {c.name} holds {compact(ok.min())} {c.unit}, below its range {range_text(c, ctx)}"
                )
            if hi is not None and ok.size and ok.max() > hi + tol:
                raise DamagedTable(
                    f"{place}: column {c.name} holds {compact(ok.max())} {c.unit}, above its range {range_text(c, ctx)}"
                )
        return self.describe(pd.DataFrame(out, index=df.index), extra)

    def with_extra(self, extra: Sequence[Column]) -> list[Column]:
        """The columns with `extra` in place of the `<field path>` placeholder."""
        out: list[Column] = []
        for c in self.columns:
            out.extend(extra) if c.name == "<field path>" else out.append(c)
        return out


def _bound(b: Bound, ctx: Mapping[str, float]) -> float | None:
    if b is None or isinstance(b, float | int):
        return None if b is None else float(b)
    return float(ctx[b]) if b in ctx else None


def range_text(c: Column, ctx: Mapping[str, float] | None = None) -> str:
    """`[lo, hi]` in words, for messages and the docs (`≥ 0`, `[0, duration]`)."""
    ctx = ctx or {}

    def show(b: Bound) -> str:
        if isinstance(b, str):
            return compact(ctx[b]) if b in ctx else b
        return compact(float(b)) if b is not None else ""

    if c.lo is None and c.hi is None:
        return "—"
    if c.hi is None:
        return f"≥ {show(c.lo)}"
    if c.lo is None:
        return f"≤ {show(c.hi)}"
    return f"[{show(c.lo)}, {show(c.hi)}]"


def compact(x: float) -> str:
    """A number in compact form: 4 significant digits, no 300-digit decimals; a boolean as
    a set-up file writes it (`true`)."""
    if isinstance(x, bool | np.bool_):
        return "true" if x else "false"
    if not isinstance(x, int | float):
        return str(x)
    if isinstance(x, int):
        return str(x) if abs(x) < 10**9 else f"{x:.4g}"
    if not math.isfinite(x):
        return str(x)
    return f"{x:.4g}"


def plus_minus(mean: float, std: float, why: str = "not computed") -> str:
    """`mean ± std` with as many decimals as the spread asks for: three while the standard
    deviation is at least 0.001 (the paper's style), else two significant digits of it, in
    scientific form when that would take more than five decimals. A mean that is not a
    number says `why` in words."""
    if not math.isfinite(mean):
        return f"— ({why})"
    if not math.isfinite(std):
        return f"{compact(mean)} (spread not computed)"
    if std == 0:
        return f"{compact(mean)} ± 0"
    e = math.floor(math.log10(abs(std)))
    decimals = 3 if e >= -3 else 1 - e
    if decimals <= 5:
        return f"{mean:.{decimals}f} ± {std:.{decimals}f}"
    k = math.floor(math.log10(max(abs(mean), abs(std))))
    digits = max(k - e + 1, 1)
    return f"({mean / 10**k:.{digits}f} ± {std / 10**k:.{digits}f})e{k}"
