"""Closed loop under model error and disturbances (docs/MODEL.md §7.3): every condition
under open loop, iLQR-gain tracking and MPC, on plants that differ from the planning model.

A robustness study (`experiments/robustness.toml`) names the conditions, the execution
modes and the perturbations — each a set of dotted set-up fields, e.g.
`"execution.plant_scale.inertia" = 1.25` — and the targets. Every (perturbation, mode) is
one set-up, validated before anything runs; all of them replay the same targets, so the
rows differ only by how the plans meet the plant. Finished (perturbation, mode, condition)
runs are cached by settings key, so Ctrl-C and a rerun resume.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
import tomllib
from pathlib import Path
from typing import Any

import pandas as pd

from . import _core, columns
from ._core import ReachSetup
from .errors import Cancelled, ConfigError, read_toml
from .reaching import check_condition, draw_targets, run_condition, settings_key, targets_array
from .results import atomic_path, metadata, now, transaction

MODES = ("open", "gains", "mpc")
#: The summary's metrics: (column, movement column, how a trial aggregates it).
METRICS = (
    ("final_error", "final_error", "mean"),
    ("settling_time", "settling_time", "mean"),
    ("settled_share", "settled", "mean"),
    ("overshoot", "overshoot", "mean"),
    ("E_in", "E_in", "sum"),
    ("E_in_pos", "E_in_pos", "sum"),
    ("E_rege", "E_rege", "sum"),
)
SUMMARY_KEYS = ["perturbation", "mode", "condition"]
CACHE_DIR = ".robustness-cache"
KEYS = {"conditions", "modes", "trials", "targets", "seed", "base", "perturbations"}


@dataclass(frozen=True)
class RobustnessSpec:
    """A robustness study: conditions × execution modes × perturbations, on shared targets.

    Parameters
    ----------
    perturbations
        Name → `{dotted path: value}` changes of the executed plant (an empty dict is the
        nominal plant).
    conditions, modes
        Which conditions and execution modes ("open", "gains", "mpc") to run.
    trials, targets, seed
        The targets, drawn once from the base set-up's sampler.
    base
        The set-up every point starts from (default: the packaged one).
    """

    perturbations: dict[str, dict[str, Any]]
    conditions: tuple[str, ...] = tuple(_core.CONDITIONS)
    modes: tuple[str, ...] = MODES
    trials: int = 20
    targets: int = 25
    seed: int = 0
    base: ReachSetup = field(default_factory=ReachSetup.default)
    content: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    @classmethod
    def packaged(cls) -> RobustnessSpec:
        """The packaged study (`experiments/robustness.toml`)."""
        return cls.from_dict(tomllib.loads(_core.PACKAGED["robustness"]))

    @classmethod
    def from_toml(cls, path: Path | str) -> RobustnessSpec:
        data = read_toml(path, "robustness file")
        return cls.from_dict(data, Path(path).parent)

    @classmethod
    def from_dict(cls, data: dict[str, Any], root: Path | None = None) -> RobustnessSpec:
        unknown = sorted(set(data) - KEYS)
        if unknown:
            raise ConfigError(
                f"robustness study: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(KEYS))}"
            )
        base = data.get("base", "packaged")
        setup = ReachSetup.default() if base == "packaged" else ReachSetup.from_toml((root or Path()) / base)
        perts = data.get("perturbations", {"nominal": {}})
        if not isinstance(perts, dict) or not perts or not all(isinstance(v, dict) for v in perts.values()):
            raise ConfigError("robustness study: [perturbations] must hold named tables of dotted fields")
        modes = tuple(data.get("modes", MODES))
        bad = [m for m in modes if m not in MODES]
        if bad or not modes:
            raise ConfigError(f"robustness study: modes {bad or '[]'}; choose from {', '.join(MODES)}")
        spec = cls(
            perturbations={str(k): dict(v) for k, v in perts.items()},
            conditions=tuple(check_condition(c) for c in data.get("conditions", _core.CONDITIONS)),
            modes=modes,
            trials=_count(data.get("trials", setup["targets.trials"]), "trials"),
            targets=_count(data.get("targets", setup["targets.per_trial"]), "targets"),
            seed=_count(data.get("seed", setup["targets.seed"]), "seed", least=0),
            base=setup,
            content=data,
        )
        spec.points()  # every point validated now, before anything runs
        return spec

    def with_sizes(
        self, trials: int | None = None, targets: int | None = None, seed: int | None = None
    ) -> RobustnessSpec:
        from dataclasses import replace

        changes: dict[str, Any] = {
            k: v for k, v in (("trials", trials), ("targets", targets), ("seed", seed)) if v is not None
        }
        return replace(self, **changes) if changes else self

    def targets_setup(self) -> ReachSetup:
        return self.base.replace(
            {"targets.trials": self.trials, "targets.per_trial": self.targets, "targets.seed": self.seed}
        )

    def points(self) -> list[tuple[str, str, ReachSetup]]:
        """(perturbation, mode, set-up) of every point, each validated."""
        base = self.targets_setup()
        out = []
        for name, changes in self.perturbations.items():
            for mode in self.modes:
                try:
                    out.append((name, mode, base.replace({**changes, "execution.mode": mode})))
                except ConfigError as exc:
                    raise ConfigError(f"perturbation {name!r}, mode {mode}: {exc}") from None
        return out


def _count(value: Any, name: str, least: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < least:
        raise ConfigError(f"robustness study: {name} must be an integer >= {least}, got {value!r}")
    return value


@dataclass
class RobustnessResult:
    """`summary`: one row per perturbation × mode × condition (trial means of the metrics,
    re-plan statistics); `movements`: every movement, with the three key columns first."""

    spec: RobustnessSpec
    summary: pd.DataFrame
    movements: pd.DataFrame
    started: Any = None

    def save(self, out: Path | str, formats: tuple[str, ...] = ("png",)) -> list[Path]:
        """`robustness.parquet` (summary), `robustness_movements.parquet`,
        `robustness.json` and the figure `robustness.png`, all or none."""
        from . import plots
        from .results import writing_into

        with writing_into(Path(out)) as folder:
            names = ["robustness.parquet", "robustness_movements.parquet", "robustness.json"]
            with transaction(folder) as tx:
                self.summary.to_parquet(tx.path("robustness.parquet"), index=False)
                self.movements.to_parquet(tx.path("robustness_movements.parquet"), index=False, compression="zstd")
                plots.robustness_figure(self.summary, {f: tx.path(f"robustness.{f}") for f in formats})
                names += [f"robustness.{f}" for f in formats]
                meta = metadata(
                    "robustness",
                    {"study": self.spec.content, "key": study_key(self.spec)},
                    self.spec.seed,
                    self.started or now(),
                )
                meta["points"] = [
                    {
                        "perturbation": p,
                        "mode": m,
                        "changes": self.spec.perturbations[p],
                        "settings_key": s.settings_key(),
                    }
                    for p, m, s in self.spec.points()
                ]
                meta["units"] = {f: columns.units(f) for f in ("robustness.parquet",)}
                tx.json(meta, "robustness.json")
            return [folder / n for n in names]


def study_key(spec: RobustnessSpec) -> str:
    """A digest of everything that determines a study's results."""
    keys = sorted(s.settings_key(f"{p}|{m}") for p, m, s in spec.points())
    return spec.targets_setup().settings_key("robustness|" + ",".join(spec.conditions) + "|" + "|".join(keys))


def robustness(
    spec: RobustnessSpec,
    *,
    jobs: int = 0,
    cache: Path | None = None,
    progress: Any = None,
) -> RobustnessResult:
    """Run the study: every condition under every mode and perturbation.

    Parameters
    ----------
    spec
        The study (`RobustnessSpec.packaged()` is the packaged one).
    jobs
        Core threads (0 = all cores); the numbers do not depend on it.
    cache
        A folder for finished runs; a rerun after Ctrl-C resumes from it.
    progress
        `progress(done, total)` over (perturbation, mode, condition) runs.
    """
    started = now()
    points = spec.points()
    table = draw_targets(spec.targets_setup())
    arr = targets_array(table)
    frames = []
    total = len(points) * len(spec.conditions)
    done = 0
    for name, mode, setup in points:
        for cond in spec.conditions:
            key = settings_key(setup, cond, arr)
            moves = _load(cache, key)
            if moves is None:
                try:
                    r = run_condition(setup, cond, table, jobs)
                except Cancelled as exc:
                    raise Cancelled(f"robustness study interrupted at {name}/{mode}/{cond}; {exc}") from None
                moves = r.movements
                _store(cache, key, moves)
            moves = moves.assign(perturbation=name, mode=mode, condition=cond)
            frames.append(moves[[*SUMMARY_KEYS, *[c for c in moves.columns if c not in SUMMARY_KEYS]]])
            done += 1
            if progress is not None:
                progress(done, total)
    movements = pd.concat(frames, ignore_index=True)
    return RobustnessResult(spec, summarise(movements), movements, started)


def summarise(movements: pd.DataFrame) -> pd.DataFrame:
    """Per perturbation × mode × condition: the mean over trials of each metric (a trial
    averages final error, settling, the settled share and overshoot over its movements
    and sums its energies), their standard deviation, and the re-plan statistics."""
    per_trial = movements.groupby([*SUMMARY_KEYS, "trial"], sort=False).agg(
        **{name: (col, how) for name, col, how in METRICS}
    )
    g = per_trial.groupby(level=SUMMARY_KEYS, sort=False)
    out = g.mean().add_suffix("_mean").join(g.std(ddof=1).fillna(0.0).add_suffix("_std"))
    m = movements.groupby(SUMMARY_KEYS, sort=False)
    out["trials"] = g.size()
    out["replans_mean"] = m["replans"].mean()
    out["replan_ms_max"] = m["replan_ms_max"].max()
    out["replan_failures"] = m["replan_failures"].sum()
    out["unconverged_plans"] = m["status"].apply(lambda s: int((~s.isin(("converged", "nothing_to_optimise"))).sum()))
    return out.reset_index()


def _load(cache: Path | None, key: str) -> pd.DataFrame | None:
    if cache is None:
        return None
    path = cache / f"{key}.parquet"
    if not path.is_file():
        return None
    try:
        return pd.read_parquet(path)
    except Exception:  # damaged (killed mid-write): recompute
        path.unlink(missing_ok=True)
        return None


def _store(cache: Path | None, key: str, moves: pd.DataFrame) -> None:
    if cache is None:
        return
    cache.mkdir(parents=True, exist_ok=True)
    with atomic_path(cache / f"{key}.parquet") as tmp:
        moves.to_parquet(tmp, index=False)


def finished(out: Path, spec: RobustnessSpec) -> RobustnessResult | None:
    """The study's saved result in `out` if its key matches and its files are whole."""
    try:
        meta = json.loads((Path(out) / "robustness.json").read_text())
        if meta["parameters"]["key"] != study_key(spec):
            return None
        summary = pd.read_parquet(Path(out) / "robustness.parquet")
        movements = pd.read_parquet(Path(out) / "robustness_movements.parquet")
    except Exception:
        return None
    expected = len(spec.perturbations) * len(spec.modes) * len(spec.conditions)
    if len(summary) != expected:
        return None
    return RobustnessResult(spec, summary, movements)


def run_into(
    out: Path, spec: RobustnessSpec, jobs: int = 0, progress: Any = None, formats: tuple[str, ...] = ("png",)
) -> RobustnessResult:
    """What `regendamp robustness` does: reuse a finished study in `out`, else run it
    (resuming from `out/.robustness-cache`) and save it."""
    import shutil

    done = finished(out, spec)
    if done is not None:
        return done
    cache = Path(out) / CACHE_DIR
    result = robustness(spec, jobs=jobs, cache=cache, progress=progress)
    result.save(out, formats)
    shutil.rmtree(cache, ignore_errors=True)
    return result


# ------------------------------------------------------------------ findings

#: The paper's orderings, as tests on one (perturbation, mode)'s summary (index: condition).
ORDERINGS = (
    ("VSVD settles fastest", lambda s: s["settling_time_mean"].idxmin() == "VSVD"),
    ("VSVD consumes the least (signed E_in)", lambda s: s["E_in_mean"].idxmin() == "VSVD"),
    ("FSFD harvests the most", lambda s: s["E_rege_mean"].idxmax() == "FSFD"),
    (
        "variable stiffness settles faster than fixed",
        lambda s: (
            max(s.loc[["VSFD", "VSVD"], "settling_time_mean"]) < min(s.loc[["FSFD", "FSVD"], "settling_time_mean"])
        ),
    ),
    ("VSVD ends closest to its targets", lambda s: s["final_error_mean"].idxmin() == "VSVD"),
)


def orderings(summary: pd.DataFrame) -> pd.DataFrame:
    """Which of the paper's orderings hold under each perturbation and mode (needs all
    four conditions)."""
    rows = []
    for (pert, mode), s in summary.groupby(["perturbation", "mode"], sort=False):
        s = s.set_index("condition")
        if set(s.index) != set(_core.CONDITIONS):
            continue
        rows.append({"perturbation": pert, "mode": mode, **{name: bool(test(s)) for name, test in ORDERINGS}})
    return pd.DataFrame(rows)


def closed_loop_cost(summary: pd.DataFrame) -> pd.DataFrame:
    """Per perturbation × condition: the positive servo work of gains and MPC relative to
    open loop, and their final errors."""
    s = summary.set_index(["perturbation", "condition", "mode"])
    rows = []
    for pert, cond in dict.fromkeys((p, c) for p, c, _ in s.index):
        if (pert, cond, "open") not in s.index:
            continue
        base = s.loc[(pert, cond, "open")]
        row: dict[str, Any] = {"perturbation": pert, "condition": cond, "final_error_open": base["final_error_mean"]}
        for mode in ("gains", "mpc"):
            if (pert, cond, mode) in s.index:
                r = s.loc[(pert, cond, mode)]
                row[f"E_in_pos_{mode}_vs_open"] = r["E_in_pos_mean"] / base["E_in_pos_mean"] - 1.0
                row[f"final_error_{mode}"] = r["final_error_mean"]
        rows.append(row)
    return pd.DataFrame(rows)


def findings_text(summary: pd.DataFrame) -> list[str]:
    """The report's section, from the numbers."""
    o = orderings(summary)
    lines = []
    if len(o):
        names = [n for n, _ in ORDERINGS]
        table = o.copy()
        for n in names:
            table[n] = table[n].map({True: "holds", False: "**fails**"})
        lines += [_markdown(table), ""]
        for n in names:
            held = o[o[n]]
            failed = ", ".join(f"{p}/{m}" for p, m in o.loc[~o[n], ["perturbation", "mode"]].itertuples(index=False))
            tail = f"; fails under {failed}" if len(held) < len(o) else ""
            lines.append(f"- *{n}*: holds in {len(held)} of {len(o)} (perturbation, mode) pairs{tail}.")
    c = closed_loop_cost(summary)
    if len(c) and "E_in_pos_mpc_vs_open" in c:
        lines += [
            "",
            "What the closed loop costs (positive servo work relative to open loop, and final error in rad):",
            "",
        ]
        show = c.copy()
        for col in [k for k in show.columns if k.endswith("_vs_open")]:
            show[col] = show[col].map(lambda v: f"{100 * v:+.1f} %")
        for col in [k for k in show.columns if k.startswith("final_error")]:
            show[col] = show[col].map(lambda v: f"{v:.2e}")
        lines += [_markdown(show)]
    return lines


def _markdown(df: pd.DataFrame) -> str:
    cols = list(df.columns)
    rows = ["| " + " | ".join(map(str, cols)) + " |", "|" + "---|" * len(cols)]
    rows += ["| " + " | ".join(str(v) for v in r) + " |" for r in df.itertuples(index=False)]
    return "\n".join(rows)
