"""What the arms of a study's comparisons may differ in: one rule, checked where studies
are declared, so that every comparison is paired by construction.

- A **cost variant** (energy study, a sweep's `variant`) changes the planner's cost only:
  `weights.*`, `starts.*` (the cold starts that the cost's local minima need) and
  `solver.smoothing` (the homotopy that its kinks need). Its arm is the study's base with
  *every* cost field taken from the variant, so an arm named `paper` plans with the
  paper's cost whatever the base's cost is.
- A **perturbation** (robustness and energy studies) changes the executed plant only: the
  `execution.*` fields of the plant, the damper, the disturbance and the sensor. The
  controller (`execution.mode`, `execution.mpc.*`) is the study's own axis or shared.
- Everything else (the planning model, the task, the metrics, the targets, the solver's
  tolerances) is the base's, shared by every arm. A study that would pair arms differing in
  it is refused with a message naming the arm and the field.
"""

from __future__ import annotations

from typing import Any

from ..errors import ConfigError, quoted, shown

#: The planner's cost: what a cost variant may set.
COST_FIELDS = ("weights.", "starts.", "solver.smoothing")
#: The executed plant, its disturbance and its sensor: what a perturbation may set.
PLANT_FIELDS = (
    "execution.plant.",
    "execution.plant_scale.",
    "execution.damper.",
    "execution.damper_scale.",
    "execution.disturbance.",
    "execution.noise_q",
    "execution.noise_qdot",
    "execution.delay",
    "execution.seed",
)


def _within(path: str, prefixes: tuple[str, ...]) -> bool:
    return any(path == p.rstrip(".") or (p.endswith(".") and path.startswith(p)) for p in prefixes)


def is_cost_field(path: str) -> bool:
    return _within(path, COST_FIELDS)


def is_plant_field(path: str) -> bool:
    return _within(path, PLANT_FIELDS)


def check_variant(name: str, fields: dict[str, Any]) -> None:
    """A cost variant's own fields (its differences from the packaged set-up): cost only."""
    for path in fields:
        if not is_cost_field(path):
            raise ConfigError(
                f"cost variant {quoted(name)} sets {shown(path)}: a cost variant changes only the planner's cost "
                "(weights.*, starts.*, solver.smoothing); the plant, task, metrics, execution and solver settings "
                "are the study's base, shared by every arm"
            )


def check_perturbation(name: str, fields: dict[str, Any]) -> None:
    """A perturbation's fields: the executed plant, disturbance and sensor only."""
    for path in fields:
        if path == "targets" or path.startswith("targets."):
            raise ValueError(
                f"perturbation {name!r} sets {shown(path)}: the targets are drawn once for every point; "
                "set trials, targets and seed in the study instead"
            )
        if path == "execution.mode":
            raise ValueError(f"perturbation {name!r} sets execution.mode: list the modes in modes instead")
        if not is_plant_field(path):
            raise ValueError(
                f"perturbation {name!r} sets {shown(path)}: a perturbation changes only the executed plant "
                "(execution.plant, plant_scale, damper, damper_scale, disturbance, noise_q, noise_qdot, delay, seed); "
                "change the planner or the controller in the study's base instead"
            )


def cost_fields(setup: Any) -> dict[str, Any]:
    """Every cost field of a reach set-up, by dotted path."""
    return {p: v for p, v in flat(setup.to_dict()).items() if is_cost_field(p)}


def cost_differences(setup: Any, reference: Any) -> dict[str, Any]:
    """The cost fields of `setup` whose values differ from `reference`'s."""
    mine, theirs = cost_fields(setup), cost_fields(reference)
    return {p: v for p, v in mine.items() if theirs.get(p) != v}


def variant_arm(base: Any, variant: Any) -> Any:
    """The arm of a cost variant: `base` with every cost field the variant's."""
    own, theirs = cost_fields(variant), cost_fields(base)
    changes = {p: v for p, v in own.items() if theirs.get(p) != v}
    return base.replace(changes) if changes else base


def flat(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables as dotted paths (`{"a": {"b": 1}}` → `{"a.b": 1}`); an empty table
    stays a value (it unsets an optional section)."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        path = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict) and v:
            out.update(flat(v, path))
        else:
            out[path] = v
    return out
