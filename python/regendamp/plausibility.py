"""Plausibility of hand-typed values (docs/plausibility.md).

Every property of the hardware has a plausible range, defined in the core next to its
field's doc (`crates/regen-core/src/setup/fields.rs`). A value inside the valid range but
outside the plausible one is accepted, with one warning of the logger `regendamp` that
names the field, the value, the range and the likely unit slip. The set-ups log them where
values are typed (`from_toml`, `from_dict`, the changed fields of `replace`), through
`emit`; `setup.warnings()` returns them as records without logging. A set-up whose link
cannot move is refused (a `ConfigError`) by the core's checks, before any plan.

`python -m regendamp.plausibility` prints the tables of docs/plausibility.md.
"""

from __future__ import annotations

import contextlib
import contextvars
import logging
from collections.abc import Iterable, Iterator
from typing import Any

log = logging.getLogger("regendamp")

#: Set-ups made inside `quiet()` log nothing: the fitted values are checked once, at the end.
_quiet = contextvars.ContextVar("regendamp_plausibility_quiet", default=False)


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Log no implausible value of the set-ups made meanwhile: a fit's trial values
    (`identify`) are not typed by hand, and its result is checked when it is written."""
    token = _quiet.set(True)
    try:
        yield
    finally:
        _quiet.reset(token)


#: The set-ups, by their field dictionaries' names, as docs/plausibility.md lists them.
SETUPS = {
    "reach": "Reaching (`experiments/reach.toml`)",
    "pendulum": "Pendulum (`experiments/pendulum.toml`)",
    "circuit-test": "Circuit test (`experiments/circuit_test.toml`)",
}


def emit(records: Iterable[dict[str, Any]], origin: str = "") -> None:
    """Log each implausible value as one warning (`origin` leads, e.g. a file's path)."""
    if _quiet.get():
        return
    for r in records:
        log.warning("%s%s", origin, r["message"])


def check(name: str, path: str, value: float) -> dict[str, Any] | None:
    """The warning record for `value` at `path` of the set-up `name` (`reach`, `pendulum`,
    `circuit-test`), or None when it is plausible (or the field is a setting)."""
    from . import _core

    return _core.plausibility_warning(name, path, float(value))


def markdown() -> str:
    """The plausible range of every hardware field, with its source, as Markdown tables."""
    from . import _core
    from .schema import compact

    sources: list[str] = []
    lines: list[str] = []
    for name, title in SETUPS.items():
        lines += [f"### {title}", "", "| field | unit | plausible | source |", "|---|---|---|---|"]
        for d in _core.field_docs(name):
            p = d["plausible"]
            if not p:
                continue
            if "like" in p:
                lines.append(f"| `{d['path']}` | {d['unit']} | as `{p['like']}.*` | — |")
                continue
            if p["source"] not in sources:
                sources.append(p["source"])
            zero = ", or 0" if p["zero"] else ""
            lines.append(
                f"| `{d['path']}` | {d['unit']} | {compact(p['lo'])} … {compact(p['hi'])}{zero} "
                f"| [{sources.index(p['source']) + 1}] |"
            )
        lines.append("")
    lines += ["Sources:", ""]
    lines += [f"{i}. {s}" for i, s in enumerate(sources, 1)]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":  # pragma: no cover - `python -m regendamp.plausibility`
    print(markdown(), end="")
