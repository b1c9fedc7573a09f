"""Study files — sweeps, robustness studies, report files — through one typed path:
pydantic models with unknown keys refused and strict types (a string where a list
belongs is an error, not a list of characters), every error one line naming the file and
the dotted field, as the set-ups' errors do. Set-up fields inside a study are checked by
the set-up itself (`setup.replace`), when the study's points are built."""

from __future__ import annotations

import math
import tomllib
import unicodedata
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, field_validator, model_validator

from .. import _core
from ..atomic import read_regular
from ..errors import ConfigError, quoted, shown
from ..schema import compact
from .arms import check_perturbation, flat

#: The most points any study may have — a sweep's grid or design, a robustness study's
#: perturbations × modes, an energy study's variants × perturbations × modes plus its
#: trade-off values (every point's set-up is built before anything runs, and each runs
#: every condition on every target). `check_size` refuses more, with the estimated time.
MAX_POINTS = 20_000
#: The most values one grid field may list or generate.
MAX_VALUES = 10_000
#: The longest perturbation name (it heads table rows).
NAME_MAX = 80
#: How deep a study file's tables and arrays may nest (the deepest of ours is 4).
MAX_DEPTH = 32
#: The largest study file read (a huge one is refused, not read into memory).
MAX_FILE_BYTES = 16 << 20


def _one_name(v: Any) -> Any:
    """A field that takes one name: a list of names is named as such (pydantic would say
    only "Input should be a valid string")."""
    if isinstance(v, list):
        hint = f" (write {quoted(v[0])} without the brackets)" if len(v) == 1 and isinstance(v[0], str) else ""
        raise ValueError(f"takes one name, not an array of them{hint}")
    if not isinstance(v, str):
        raise ValueError(f"takes one name (a string), not {_toml_kind(v)}")
    return v


#: A field that takes one name (a path, an experiment, a set-up, a variant).
Name = Annotated[str, Field(min_length=1), BeforeValidator(_one_name)]
Count = Annotated[int, Field(ge=1)]
#: Characters that reorder the text around them (a description may not hold them).
BIDI_CONTROLS = frozenset("\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069")
Seed = Annotated[int, Field(ge=0, le=2**63 - 1)]
Scalar = bool | int | float | str
#: A set-up field's value inside a study: a scalar, a list, or a table (a pulse).
FieldValue = Scalar | list[Any] | dict[str, Any]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


def _finite(values: list[float], what: str) -> None:
    for v in values:
        if isinstance(v, float) and not math.isfinite(v):
            raise ValueError(f"{what} must be finite numbers")


class FieldSpec(_Model):
    """One swept field: a dotted set-up path and its grid values (`values`, or `linspace` /
    `logspace` = [lo, hi, n]) or, for a sampled design, its `range` = [lo, hi]."""

    path: Name
    values: Annotated[list[Scalar], Field(min_length=1, max_length=MAX_VALUES)] | None = None
    linspace: Annotated[list[float | int], Field(min_length=3, max_length=3)] | None = None
    logspace: Annotated[list[float | int], Field(min_length=3, max_length=3)] | None = None
    range: Annotated[list[float | int], Field(min_length=2, max_length=2)] | None = None

    @field_validator("values", mode="before")
    @classmethod
    def _scalars(cls, v: Any) -> Any:
        # A sweep's values head the rows of its table: one number, string or boolean each
        # (pydantic would name the union's last member: "Input should be a valid boolean").
        for i, x in enumerate(v if isinstance(v, list) else []):
            if not isinstance(x, bool | int | float | str):
                raise ValueError(f"item {i} must be a number, a string or a boolean, not a {type(x).__name__}")
        return v

    @model_validator(mode="after")
    def _one_kind(self) -> FieldSpec:
        given = [k for k in ("values", "linspace", "logspace", "range") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of values, linspace, logspace (a grid) or range (a sampled design)")
        for kind in ("linspace", "logspace"):
            spec = getattr(self, kind)
            if spec is not None:
                lo, hi, n = spec
                _finite([float(lo), float(hi)], f"{kind}'s lo and hi")
                if (isinstance(n, float) and not n.is_integer()) or not 1 <= n <= MAX_VALUES:
                    raise ValueError(f"{kind} = [lo, hi, n] needs an integer n in [1, {MAX_VALUES}]")
                if kind == "logspace" and not (lo > 0 and hi > 0):
                    raise ValueError("logspace = [lo, hi, n] needs lo, hi > 0 (the values themselves, not exponents)")
        if self.range is not None:
            lo, hi = self.range
            _finite([float(lo), float(hi)], "range")
            if not lo <= hi:
                raise ValueError(f"range = [{compact(lo)}, {compact(hi)}] needs lo <= hi")
        if self.values is not None:
            _finite([v for v in self.values if isinstance(v, float)], "values")
        for kind in ("linspace", "logspace"):
            spec = getattr(self, kind)
            if spec is not None and spec[0] == spec[1] and spec[2] > 1:
                raise ValueError(f"{kind} = [lo, hi, n] with lo = hi gives {spec[2]} equal values; list it once")
        return self

    def grid(self) -> list[Any]:
        """The field's grid values."""
        import numpy as np

        if self.values is not None:
            return list(self.values)
        kind = "linspace" if self.linspace is not None else "logspace"
        spec = self.linspace if self.linspace is not None else self.logspace
        if spec is None:
            raise ValueError(f"{self.path}: a grid needs values, linspace or logspace, not range")
        lo, hi, n = spec
        values = np.linspace(lo, hi, int(n)) if kind == "linspace" else np.geomspace(lo, hi, int(n))
        return [float(v) for v in values]


class Design(_Model):
    """`grid` (every combination of the fields' values), or `random` / `latin_hypercube`:
    `n` points drawn in the fields' ranges with `seed`."""

    kind: Literal["grid", "random", "latin_hypercube"] = "grid"
    n: Annotated[int, Field(ge=1)] | None = None  # at most MAX_POINTS: `check_size`
    seed: Seed = 0

    @model_validator(mode="after")
    def _n(self) -> Design:
        if self.kind != "grid" and self.n is None:
            raise ValueError(f"a {self.kind} design needs n, the number of points")
        if self.kind == "grid" and self.n is not None:
            raise ValueError("a grid has as many points as the fields' values make; n is for sampled designs")
        return self


class _Study(_Model):
    description: str = ""
    base: Name = "packaged"

    @field_validator("description")
    @classmethod
    def _text(cls, v: str) -> str:
        # It is written into the study's Markdown as it is: lines of text, no terminal
        # escapes, NULs or direction overrides.
        for c in v:
            if c not in "\n\t" and (unicodedata.category(c) == "Cc" or c in BIDI_CONTROLS):
                raise ValueError(f"must be text (lines and tabs), not control characters such as {quoted(c)}")
        return v

    conditions: Annotated[list[str], Field(min_length=1)] | None = None
    trials: Count | None = None
    targets: Count | None = None
    seed: Seed | None = None

    @field_validator("conditions")
    @classmethod
    def _unique(cls, v: list[str] | None) -> list[str] | None:
        if v is not None and len({c.lower() for c in v}) != len(v):
            raise ValueError("a condition is listed twice")
        return v


class SweepFile(_Study):
    """A design study (docs/sweeps.md)."""

    experiment: Name
    fields: Annotated[list[FieldSpec], Field(min_length=1, max_length=16)]
    design: Design = Design()
    #: The cost variant every point plans with (reach only; experiments/variants/ or a
    #: partial reach file): its whole cost laid over the base (studies/arms.py).
    variant: Annotated[str, Field(min_length=1)] | None = None

    @field_validator("experiment")
    @classmethod
    def _known(cls, v: str) -> str:
        names = ("reach", "pendulum", "circuit-test")
        if v not in names:
            raise ValueError(f"{v!r} is not an experiment; choose from {', '.join(names)}")
        return v

    @model_validator(mode="after")
    def _fields(self) -> SweepFile:
        paths = [f.path for f in self.fields]
        if len(set(paths)) != len(paths):
            raise ValueError(f"a field is swept twice ({', '.join(paths)})")
        sampled = self.design.kind != "grid"
        for i, f in enumerate(self.fields):
            if sampled and f.range is None:
                raise ValueError(f"fields[{i}] ({f.path}): a {self.design.kind} design needs range = [lo, hi]")
            if not sampled and f.range is not None:
                raise ValueError(f"fields[{i}] ({f.path}): range is for sampled designs; a grid needs values")
        return self

    def size(self) -> int:
        """The number of points: the grid's combinations, or the sampled design's n."""
        if self.design.kind != "grid":
            return self.design.n or 0
        return math.prod(len(f.grid()) for f in self.fields)


class RobustnessFile(_Study):
    """A robustness study: conditions × execution modes × perturbations of the executed
    plant (each a table of dotted reach set-up fields), on shared targets."""

    modes: Annotated[list[Literal["open", "gains", "mpc"]], Field(min_length=1)] = ["open", "gains", "mpc"]
    perturbations: Annotated[dict[str, dict[str, FieldValue]], Field(min_length=1)]

    @field_validator("modes")
    @classmethod
    def _unique_modes(cls, v: list[str]) -> list[str]:
        if len(set(v)) != len(v):
            raise ValueError("a mode is listed twice")
        return v

    @field_validator("perturbations", mode="before")
    @classmethod
    def _dotted(cls, v: Any) -> Any:
        # TOML reads an unquoted `execution.plant_scale.inertia = 1.25` as nested tables.
        if isinstance(v, dict):
            return {name: flat(fields) if isinstance(fields, dict) else fields for name, fields in v.items()}
        return v

    @field_validator("perturbations")
    @classmethod
    def _own_fields(cls, v: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
        _check_names("perturbation", list(v))
        # Two perturbations of the same fields are the same arm twice (studies/arms.py says
        # which fields a perturbation may set).
        seen: dict[str, str] = {}
        for name, fields in v.items():
            same = seen.setdefault(repr(sorted(fields.items())), name)
            if same != name:
                raise ValueError(
                    f"perturbations {quoted(same)} and {quoted(name)} are the same plant (the same fields)"
                )
            for path in fields:
                if not path.isprintable() or not all(path.split(".")):
                    raise ValueError(f"perturbation {name!r} sets {quoted(path)}: not a dotted field path")
            check_perturbation(name, fields)
        return v


class Tradeoff(_Model):
    """The energy weight's sweep: one variant, the field(s) set to each value (several
    fields take the same value), on the nominal plant and open loop."""

    variant: Name
    field: (
        Annotated[str, Field(min_length=1)]
        | Annotated[list[Annotated[str, Field(min_length=1)]], Field(min_length=1, max_length=4)]
    )
    values: Annotated[list[float | int], Field(min_length=1, max_length=MAX_VALUES)]

    @model_validator(mode="after")
    def _values(self) -> Tradeoff:
        for f in self.fields:
            if not f.startswith("weights.") or not f.isprintable() or not all(f.split(".")):
                raise ValueError(f"field {quoted(f)}: the trade-off sweeps an energy weight, a field of [weights]")
        if len(set(self.fields)) != len(self.fields):
            raise ValueError("a field is listed twice")
        _finite([float(v) for v in self.values], "values")
        if any(v < 0 for v in self.values):
            raise ValueError("values are weights: they must be >= 0")
        again = repeated(list(self.values))
        if again is not None:
            raise ValueError(f"the value {compact(float(again))} is given twice")
        return self

    @property
    def fields(self) -> list[str]:
        return [self.field] if isinstance(self.field, str) else list(self.field)


class EnergyFile(RobustnessFile):
    """The energy-cost study: conditions × cost variants × perturbations × modes, and the
    trade-off sweep of one variant's energy weight."""

    variants: Annotated[list[Annotated[str, Field(min_length=1)]], Field(min_length=1, max_length=16)]
    tradeoff: Tradeoff | None = None

    @field_validator("variants")
    @classmethod
    def _unique_variants(cls, v: list[str]) -> list[str]:
        if len(set(v)) != len(v):
            raise ValueError("a variant is listed twice")
        _check_names("variant", v)
        return v


def repeated(values: list[Any]) -> Any:
    """The first value of `values` given again (as a set-up field takes it: 1 and 1.0 are
    one number, true is not 1), or None."""
    seen = set()
    for v in values:
        key = (
            ("bool", v)
            if isinstance(v, bool)
            else ("number", float(v))
            if isinstance(v, int | float)
            else ("", repr(v))
        )
        if key in seen:
            return v
        seen.add(key)
    return None


def duration(seconds: float) -> str:
    """A run time in words: `40 s`, `12 min`, `3.5 h`, `9.1 days`."""
    for unit, size in (("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= 2 * size:
            return f"{seconds / size:.2g} {unit}" if seconds < 10 * size else f"{seconds / size:.0f} {unit}"
    return f"{seconds:.2g} s"


def check_size(
    origin: str, made: str, points: int, conditions: int, point_seconds: Callable[[], float], hint: str
) -> None:
    """Refuse a study of more than `MAX_POINTS` points (`made`: how its points are made,
    `a × b`), before any point is built, naming its size and its estimated single-core
    run time (`point_seconds()`: one point under one condition, roughly)."""
    if points > MAX_POINTS:
        seconds = points * conditions * point_seconds()
        raise ConfigError(
            f"{origin}: {made} = {points:,} points; at most {MAX_POINTS:,} "
            f"({points * conditions:,} tasks would take about {duration(seconds)} of single-core work); {hint}"
        )


def _check_names(kind: str, names: list[str]) -> None:
    """A perturbation's or a cost variant's name heads rows of the study's Markdown files
    and result tables: printable, 1 to NAME_MAX characters, no `|`, no spaces at either end
    (Markdown's `**name**` then renders), and no two the same text in other encodings."""
    for name in names:
        if name != name.strip() or not name or not name.isprintable() or "|" in name or len(name) > NAME_MAX:
            raise ValueError(
                f"{kind} name {quoted(name)} must be printable text of 1 to {NAME_MAX} characters "
                "without |, and without spaces at either end"
            )
    if len({unicodedata.normalize("NFC", n) for n in names}) != len(names):
        raise ValueError(f"two {kind} names are the same text (they differ only in how it is encoded)")


class ReportFile(_Model):
    """`[reach]`, `[pendulum]`, `[circuit_test]`: each a table laid over the packaged
    set-up, or the name of an experiment file (relative to the report file)."""

    reach: dict[str, Any] | str = {}
    pendulum: dict[str, Any] | str = {}
    circuit_test: dict[str, Any] | str = {}

    @field_validator("reach", "pendulum", "circuit_test", mode="before")
    @classmethod
    def _table_or_file(cls, v: Any) -> Any:
        # (pydantic would name the union's last member: "Input should be a valid string").
        if not isinstance(v, dict | str):
            raise ValueError(f"must be a table of set-up fields or the name of an experiment file, not {_toml_kind(v)}")
        if isinstance(v, str) and not v.strip():
            raise ValueError("must be a table of set-up fields or the name of an experiment file, not an empty name")
        return v


def _toml_kind(v: Any) -> str:
    """What a TOML value is, as the format names it."""
    kinds = [(bool, "a boolean"), (int, "an integer"), (float, "a float"), (list, "an array"), (dict, "a table")]
    return next((name for t, name in kinds if isinstance(v, t)), "a date or time")


def _where(loc: tuple[Any, ...], data: Any, missing: bool = False) -> str:
    """An error's location as the file writes it (`tradeoff.field`, `fields[0].values`).

    pydantic puts the members of a union it tried (`constrained-str`, `dict[str,any]`) into
    the location too; walking `data` along it tells them from the file's own keys, which
    may be spelt the same (`list`, `a[1]`). A missing key (`missing`), the last part, is
    not in the data and is named all the same. Keys are shown as `shown` writes them."""
    out, node = "", data
    for i, part in enumerate(loc):
        if isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            out += f"[{part}]"
            node = node[part]
        elif (isinstance(node, dict) and part in node) or (missing and i == len(loc) - 1):
            out += ("." if out else "") + shown(str(part))
            node = node.get(part) if isinstance(node, dict) else None
    return out


def _check_depth(data: Any, origin: str) -> None:
    """Refuse tables or arrays nested more than `MAX_DEPTH` deep (validating them would
    recurse until Python gives up), naming where."""
    stack: list[tuple[Any, str, int]] = [(data, "", 0)]
    while stack:
        node, where, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise ConfigError(f"{origin}: {where}: tables and arrays nest more than {MAX_DEPTH} deep")
        if isinstance(node, dict):
            stack += [(v, f"{where}.{shown(str(k))}" if where else shown(str(k)), depth + 1) for k, v in node.items()]
        elif isinstance(node, list):
            stack += [(v, f"{where}[{i}]", depth + 1) for i, v in enumerate(node)]


def parse(model: type[_Model], data: Any, origin: str) -> Any:
    """`data` as `model`, or a one-line `ConfigError` naming `origin` and the field."""
    if not isinstance(data, dict):
        raise ConfigError(f"{origin}: must be a table of keys")
    _check_depth(data, origin)
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        e = exc.errors(include_url=False)[0]
        where = _where(tuple(e["loc"]), data, missing=e["type"] == "missing")
        msg = str(e["msg"]).removeprefix("Value error, ")
        if e["type"] == "extra_forbidden":
            msg = "unknown key"
        elif e["type"] == "missing":
            msg = "missing"
        bad = e.get("input")
        shown_bad = quoted(bad) if isinstance(bad, str) else str(bad).lower() if isinstance(bad, bool) else repr(bad)
        got = (
            f" (got {shown_bad})"
            if isinstance(bad, str | bool | int | float) and e["type"] not in ("missing", "extra_forbidden")
            else ""
        )
        raise ConfigError(f"{origin}: {where + ': ' if where else ''}{msg}{got}") from None


def read(model: type[_Model], path: str | Path, what: str) -> tuple[Any, dict[str, Any], Path | None]:
    """A study file (a path, or the name of a packaged study) as `model`, its content as
    read, and the folder its relative paths start from (None for a packaged study)."""
    text, origin, root = load_text(path, what)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{origin} is not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{origin} is not valid TOML: tables or arrays nest too deeply") from None
    return parse(model, data, origin), data, root


def load_text(path: str | Path, what: str) -> tuple[str, str, Path | None]:
    """The text of a study file, or of the packaged study of that name (`damper_design`,
    `robustness`), with how to name it in messages."""
    p = Path(path)
    if p.is_file():
        try:
            return read_regular(p, MAX_FILE_BYTES, follow=True).decode(), f"{what} {p}", p.parent
        except UnicodeDecodeError:
            raise ConfigError(f"{what} {p} is not valid TOML: not UTF-8 text") from None
        except OSError as exc:
            raise ConfigError(f"cannot read {what} {p}: {exc.strerror or exc}") from None
    if p.exists():
        raise ConfigError(f"{what} {p} is not a file")
    for name in (f"sweeps/{p.stem}", p.stem):
        if p.parent == Path(".") and p.suffix in ("", ".toml") and name in _core.PACKAGED:
            return _core.PACKAGED[name], f"packaged {what} {p.stem}", None
    raise ConfigError(f"no {what} {path} (and no packaged study of that name; {_packaged_hint(what, str(path))})")


def _packaged_hint(what: str, name: str) -> str:
    """The packaged studies a name may have meant, closest first (`damper_desing`)."""
    import difflib

    kinds = {"sweep": packaged_sweeps(), "robustness": ["robustness"], "energy": ["energy"]}
    names = next((v for k, v in kinds.items() if what.startswith(k)), packaged_sweeps())
    close = difflib.get_close_matches(Path(name).stem, names, n=1, cutoff=0.6)
    mean = f"did you mean {close[0]}? " if close else ""
    return f"{mean}packaged: {', '.join(names)}"


def base_setup(cls: Any, base: str, root: Path | None, origin: str, field: str = "base") -> Any:
    """The set-up a name stands for, in a study's `base` or a report file's section
    (`field`, which errors name): `packaged`, a packaged cost variant of the reach set-up
    (`variants/both` or `both`, experiments/variants/), or an experiment file (relative to
    the folder of the file that names it)."""
    if base == "packaged":
        return cls.default()
    name = base.removeprefix("variants/")
    if cls.NAME == "reach" and f"variants/{name}" in _core.PACKAGED and not (root and (root / base).is_file()):
        return variant(name)
    path = Path(base)
    if not path.is_absolute() and root is not None:
        path = root / path
    try:
        return cls.from_toml(path)
    except ConfigError as exc:
        raise ConfigError(f"{origin}: {field} = {quoted(base)}: {exc}") from None


def base_source(cls: Any, base: str | Any, root: Path | None) -> dict[str, Any]:
    """Where a study's base came from, for its manifest: `kind` (`packaged`, `variant`, `file`
    or `object`, a set-up passed to the API), its `name` and, for a file, its resolved path
    and the SHA-256 of its bytes (a colleague's copy of the folder names the file it was
    made from and whether a file of that name is still the same)."""
    if not isinstance(base, str):
        return {"kind": "object", "name": type(base).__name__, "path": None, "sha256": None}
    if base == "packaged":
        return {"kind": "packaged", "name": "packaged", "path": None, "sha256": None}
    name = base.removeprefix("variants/")
    if cls.NAME == "reach" and f"variants/{name}" in _core.PACKAGED and not (root and (root / base).is_file()):
        return {"kind": "variant", "name": name, "path": None, "sha256": None}
    path = Path(base)
    if not path.is_absolute() and root is not None:
        path = root / path
    from ..atomic import sha256

    try:
        digest = sha256(path) if path.is_file() else None
    except OSError:
        digest = None
    return {"kind": "file", "name": base, "path": str(path.resolve()), "sha256": digest}


def provenance(base: Any, source: dict[str, Any]) -> dict[str, Any]:
    """A study's base, as its manifest records it: where it came from (`base_source`), its
    settings key, every setting that differs from the packaged defaults, and the full
    resolved set-up (with the study's targets), as a reach manifest records its own."""
    from ..schema import compact

    return {
        **source,
        "experiment": type(base).NAME,
        "settings_key": base.settings_key(_core.__version__),
        "differences_from_defaults": [
            {"field": path, "value": value, "default": default} for path, value, default in base.differences()
        ],
        "setup": base.to_dict(),
        "shown": {path: compact(value) for path, value, _ in base.differences()},
    }


@dataclass(frozen=True)
class StudyFile:
    """A study's file, read and validated: its model, content as read, the folder its
    relative paths start from, the name its errors start with, the experiment it runs, its
    base set-up (with the targets of the flags or the file), its conditions and where the
    base came from (`provenance`, for the manifest)."""

    spec: Any
    content: dict[str, Any]
    root: Path | None
    origin: str
    experiment: Any
    base: Any
    conditions: tuple[str, ...]
    provenance: dict[str, Any]

    @property
    def base_key(self) -> str:
        """The resolved base's settings key: part of the study's key, so that a changed
        base file is a new study, whatever the points override."""
        return str(self.provenance["settings_key"])


def read_study(
    model: type[_Model],
    source: str | Path | dict[str, Any],
    what: str,
    *,
    trials: int | None,
    targets: int | None,
    seed: int | None,
    conditions: list[str] | None = None,
    file_what: str | None = None,
    base: Any = None,
) -> StudyFile:
    """A study from a file (`file_what`, default `what`, names it in errors), the name of a
    packaged one, or a file's content; `trials`, `targets`, `seed` and `conditions`
    override the file's when given, and so does `base` (a name as the file's `base` takes,
    or a set-up object of the study's experiment; a content dict may hold such an object as
    its `base` too). It runs its `experiment` field's experiment, else reach."""
    from ..errors import InvalidInput
    from ..experiments import get

    if isinstance(source, dict):
        if base is None and "base" in source and _is_setup(source["base"]):
            base = source["base"]
        if _is_setup(source.get("base")):
            source = {**source, "base": "packaged"}  # (the object stands in for the name)
        spec, content, root, origin = parse(model, source, what), source, None, what
    else:
        spec, content, root = read(model, source, file_what or what)
        origin = f"{file_what or what} {source}"
    exp = get(getattr(spec, "experiment", "reach"))
    if base is not None and not isinstance(base, str) and not isinstance(base, exp.setup_class):
        kind = "a set-up object" if _is_setup(base) else f"a {type(base).__name__}"
        raise ConfigError(
            f"{origin}: base must be a name (packaged, a cost variant, an experiment file) or a "
            f"{exp.setup_class.__name__} for a {exp.name} study, not {kind}"
        )
    if isinstance(base, str) and not base.strip():
        raise ConfigError(f"{origin}: base must name a set-up, not be empty")
    given = spec.base if base is None else base
    source_info = base_source(exp.setup_class, given, root)
    resolved = given if not isinstance(given, str) else base_setup(exp.setup_class, given, root, origin)
    if not isinstance(given, str):
        content = {**content, "base": f"<{type(given).__name__} object: see base.setup>"}
    try:
        resolved = exp.base_setup(
            resolved,
            trials if trials is not None else spec.trials,
            targets if targets is not None else spec.targets,
            seed if seed is not None else spec.seed,
        )
        chosen = exp.parse_conditions(conditions if conditions else spec.conditions)
    except (InvalidInput, ConfigError) as exc:
        raise ConfigError(f"{origin}: {exc}") from None
    return StudyFile(spec, content, root, origin, exp, resolved, chosen, provenance(resolved, source_info))


def _is_setup(value: Any) -> bool:
    """Whether `value` is one of the core's set-up objects."""
    return isinstance(value, _core.ReachSetup | _core.PendulumSetup | _core.CircuitSetup)


def variant(name: str, root: Path | None = None) -> Any:
    """The reach set-up of a cost variant: a packaged one (`paper`, `regeneration`,
    `positive_work`, `both`) or a partial reach file (relative to `root`)."""
    from .._core import ReachSetup

    key = f"variants/{Path(name).stem}" if Path(name).suffix in ("", ".toml") else ""
    local = (root / name) if root is not None else Path(name)
    try:
        is_file = local.is_file()
    except OSError as exc:  # e.g. a name too long for a file name
        raise ConfigError(f"cost variant {quoted(name)}: {exc.strerror or exc}") from None
    if is_file:
        return ReachSetup.from_toml(local)
    if key in _core.PACKAGED and "/" not in name.removeprefix("variants/"):
        try:
            return ReachSetup.from_dict(tomllib.loads(_core.PACKAGED[key]))
        except ConfigError as exc:  # pragma: no cover - the packaged files are tested
            raise ConfigError(f"packaged variant {name}: {exc}") from None
    choices = ", ".join(packaged_variants())
    raise ConfigError(f"no cost variant {quoted(name)}: choose from {choices} or give a reach file")


def packaged_variants() -> list[str]:
    """Names of the packaged cost variants (experiments/variants/)."""
    return sorted(n.split("/", 1)[1] for n in _core.PACKAGED if n.startswith("variants/"))


def packaged_sweeps() -> list[str]:
    """Names of the packaged sweep studies (experiments/sweeps/)."""
    return sorted(n.split("/", 1)[1] for n in _core.PACKAGED if n.startswith("sweeps/"))
