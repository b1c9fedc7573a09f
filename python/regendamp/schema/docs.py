"""docs/columns.md, rendered from the schema: every table's columns and the one manifest
layout (`python -m regendamp.schema > docs/columns.md`; a test fails when they differ)."""

# ruff: noqa: E501
from __future__ import annotations

from dataclasses import dataclass

from .columns import range_text
from .tables import _tables

INTRO = """# Column dictionary

Every table the commands write (and the frames the API returns), column by column, in
file order; generated from `python/regendamp/schema/tables.py` (`python -m regendamp.schema >
docs/columns.md`; a test fails when the two differ). Units are SI: rad, rad/s, rad/s²,
N·m/rad (stiffness), N·m·s/rad (damping), W·s²/rad² (regeneration coefficient $P_0$,
power per squared speed), J, W, s, rad²·s; "1" marks a dimensionless number and "—" a
label or index. Planning and re-planning wall times are in ms, and the report prints
Table I's overshoot in 1e-2 rad²·s, as the paper. Units are never part of a column's name.
The frames the API returns carry the same dictionary in `df.attrs`: `attrs["table"]` (the
table's name below), `attrs["units"]` and `attrs["columns"]` (each column's unit and
meaning). A quantity has one name, unit and meaning in every table: `<x>_mean` and
`<x>_std` are over trials (energies per trial), `<x>_share` over movements, and
`E_*_per_movement` the energies per movement, comparable between runs of other sizes.
The *range* is the physical range every value must lie in: a result file holding a value
outside it is treated as damaged and recomputed. Symbols and definitions are those of
[`MODEL.md`](MODEL.md), cited by section.

Status values (`status` columns): `converged`, `iteration_limit`, `line_search_failed`,
`non_finite`, `regularization_limit`, `stopped` (by an API callback) and
`nothing_to_optimise` (every control fixed by its bounds, as in FSFD and the pendulum's
critical case) (MODEL.md §6.3).

A cost `J` is the optimal-control cost of MODEL.md §3.2 / §4.6 evaluated on the executed
states and controls; its unit is the weights' (unit "1" below: the weights carry the
physical units).
"""


@dataclass(frozen=True)
class ManifestKey:
    key: str
    meaning: str
    unit: str = "—"


#: The one manifest schema (regendamp.store): every result unit's `<unit>.json`.
MANIFEST_KEYS: tuple[ManifestKey, ...] = (
    ManifestKey("schema", "`regendamp-manifest/1`: the version of this layout"),
    ManifestKey(
        "unit",
        "the name of the result unit the manifest describes (`circuit_test`, `pendulum`, `targets`, `reach_VSVD`, `summary`, `report`, `sweep`, `robustness`, `energy`)",
    ),
    ManifestKey("command", "the command that wrote it (`report` when the report ran an experiment)"),
    ManifestKey(
        "key",
        "the settings key: a digest of everything that determines the unit's numbers (set-up, conditions, targets, the core's version); a unit is reused only when its key is the one asked for",
    ),
    ManifestKey(
        "inputs",
        "`{unit: key}` of the units it was computed from (a reach condition: the targets; the report: every experiment); when one of them is rewritten with another key, this unit is stale and removed in the same commit",
    ),
    ManifestKey(
        "files",
        "`{file: {sha256, bytes, rows, table}}`: every file of the unit with its checksum (a file that does not match is damaged and recomputed), its row count and its schema in this dictionary",
    ),
    ManifestKey("units", "`{file: {column: unit}}` of every table of the unit, from this dictionary"),
    ManifestKey("setup", "the full set-up (every field) or the study file that made the unit"),
    ManifestKey("seed", "seed of the random numbers (circuit noise, targets); `null` where none is used", "1"),
    ManifestKey(
        "run",
        "how it ran: `jobs` (core threads asked for; 0 = all cores), and for studies `executor`, `workers`, `scheduler`, `chunks`",
    ),
    ManifestKey(
        "details",
        "what the unit adds: solver status counts and resumed trials (reach), cost histories (pendulum), points and errors (studies), findings (report)",
    ),
    ManifestKey("argv", "the command line"),
    ManifestKey("regendamp_version, core_version", "versions of the Python package and of the Rust extension"),
    ManifestKey("build_profile", "build profile of the extension (`release`, `debug`)"),
    ManifestKey("git_sha, git_dirty", "the commit the extension was built from, and whether the tree had changes then"),
    ManifestKey("python, platform, numpy, pandas, matplotlib, pyarrow", "versions of the interpreter and libraries"),
    ManifestKey("started, finished", "ISO 8601 UTC time stamps, to the second"),
)


COMMITS = """
A unit is committed by renaming its files onto their names and its manifest last. Just
before, the commit writes a journal `.<unit>.commit` (`regendamp-commit/1`: the temporary
name of each file and of the manifest, the old version's files to remove, the units made
stale). A run killed during the renames leaves the journal. The next command that writes
into the folder finishes that commit from it, since every file of the commit was already
whole, and then removes the killed run's other temporary files. `regendamp summary` names
a commit that is still pending, and any visible file that no manifest lists. Readers take
no lock. While a command writes, `summary` may show one of its units as not whole.
"""


def markdown() -> str:
    """docs/columns.md."""
    out = [INTRO.rstrip(), ""]
    for t in _tables:
        out += [
            f"## `{t.name}` — {t.description}",
            "",
            "| column | type | unit | range | meaning |",
            "|---|---|---|---|---|",
        ]
        for c in t.columns:
            kind = c.dtype + (" or null" if c.nullable else "")
            out.append(f"| `{c.name}` | {kind} | {c.unit} | {range_text(c)} | {c.meaning} |")
        out += ["", t.note, ""] if t.note else [""]
    out += [
        "## JSON manifests",
        "",
        "Every result unit (a set of files that appear together) has a manifest `<unit>.json`",
        "beside its files, all in one layout (`regendamp.store`):",
        "",
        "| key | unit | meaning |",
        "|---|---|---|",
        *[f"| `{k.key}` | {k.unit} | {k.meaning} |" for k in MANIFEST_KEYS],
        "",
        COMMITS.strip(),
        "",
    ]
    return "\n".join(out).rstrip() + "\n"
