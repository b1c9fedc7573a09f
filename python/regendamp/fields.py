"""Set-up fields with their units, ranges and meanings (`regendamp show --units`), from
the core's field dictionary (`_core.field_docs`, one entry per leaf of every set-up)."""

from __future__ import annotations

from typing import Any

from . import _core


def docs(setup_class: Any) -> dict[str, dict[str, str]]:
    """`{dotted path: {unit, range, meaning}}` of every field of a set-up class."""
    return {d["path"]: d for d in _core.field_docs(setup_class.NAME)}


def unit(setup_class: Any, path: str) -> str:
    """A field's unit ("as the field" when the path names no leaf)."""
    return docs(setup_class).get(path, {}).get("unit", "as the field")


def field_table(setup: Any) -> str:
    """Every field of `setup` with its value, unit, range and meaning, as text."""
    rows = [("field", "value", "unit", "range", "meaning")]
    d = docs(type(setup))
    for path, value in _leaves(setup.to_dict()):
        doc = d.get(path, {})
        rows.append((path, _show(value), doc.get("unit", "?"), doc.get("range", "?"), doc.get("meaning", "?")))
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    return "\n".join("  ".join(r[i].ljust(widths[i]) for i in range(4)) + "  " + r[4] for r in rows) + "\n"


def _leaves(d: dict[str, Any], prefix: str = "") -> Any:
    for k, v in d.items():
        p = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict) and v:
            yield from _leaves(v, p)
        else:
            yield p, v


def _show(v: Any) -> str:
    from .schema import compact

    if isinstance(v, float):
        return compact(v)
    if isinstance(v, list) and len(v) > 4:
        return f"[{', '.join(_show(x) for x in v[:3])}, … ({len(v)})]"
    if isinstance(v, list):
        return "[" + ", ".join(_show(x) for x in v) + "]"
    return str(v)
