"""One vocabulary: a quantity has one name, unit and meaning in every table; every table a
command writes is in the schema and docs/columns.md; the frames the API returns carry
their units and the schema's column docs in `attrs`."""

import re
from pathlib import Path

import numpy as np
import pytest

import regendamp as rd
from regendamp import schema
from regendamp.executors import Local
from regendamp.studies import energy as en
from regendamp.studies import robustness as rb

ROOT = Path(__file__).resolve().parents[1]
#: The tables that aggregate movements into statistics (one row per condition and point).
AGGREGATES = ("table1.csv", "sweep.parquet", "energy.parquet", "robustness.parquet")
#: The quantities every aggregate table gives, by one name each.
SHARED = (
    "settled_share",
    "arrived_share",
    "settling_time_mean",
    "settling_time_std",
    "overshoot_mean",
    "arrival_time_mean",
    "overshoot_arrived_mean",
    "final_error_mean",
    "E_in_mean",
    "E_in_pos_mean",
    "E_rege_mean",
    "E_net_mean",
    "E_net_std",
    "E_in_per_movement",
    "E_in_pos_per_movement",
    "E_rege_per_movement",
    "E_net_per_movement",
    "trials",
    "movements",
    "unconverged",
)


def test_every_aggregate_table_names_each_quantity_alike():
    for name in AGGREGATES:
        names = schema.table(name).names
        missing = [q for q in SHARED if q not in names]
        assert not missing, f"{name} lacks {missing}"


def test_no_quantity_has_two_names():
    # A `_share` is over movements: never also a `_share_mean` elsewhere; a count of
    # unconverged plans is `unconverged` everywhere.
    for t in schema.TABLES.values():
        for c in t.names:
            assert not c.endswith("_share_mean"), f"{t.name}.{c}: a share is named `<x>_share` (as in Table I)"
            assert c != "unconverged_plans", f"{t.name}.{c}: the count is `unconverged` (as in Table I)"
    # One name, one unit: in every table a column of a given name has the same unit. (The
    # pendulum's controls are its own model's: its u2 commands the stiffness, MODEL.md §3;
    # scores.csv names each score, unit 1, by its axis, as the paper's radar does.)
    units: dict[str, dict[str, str]] = {}
    for t in schema.TABLES.values():
        for c in t.columns:
            if (t.name, c.name) != ("pendulum_traj.csv", "u2") and t.name != "scores.csv":
                units.setdefault(c.name, {})[t.name] = c.unit
    for name, by_table in units.items():
        assert len(set(by_table.values())) == 1, f"{name} has units {by_table}"


def test_energies_say_per_what_they_are():
    for name in AGGREGATES:
        t = schema.table(name)
        assert "per trial" in t.description and "per movement" in t.description, name
        for c in t.columns:
            if c.name.endswith("_per_movement"):
                assert c.unit == "J" and "per movement" in c.meaning


def test_every_written_table_is_documented():
    doc = (ROOT / "docs" / "columns.md").read_text()
    assert doc == schema.markdown(), "run `python -m regendamp.schema > docs/columns.md`"
    written = set()
    for path in (ROOT / "python" / "regendamp").rglob("*.py"):
        written |= set(re.findall(r"\"([A-Za-z_0-9]+\.(?:csv|parquet))\"", path.read_text()))
    assert "energy.parquet" in written
    for name in sorted(written):
        assert name in schema.TABLES, f"{name} is written but not in the schema"
        assert f"## `{name}`" in doc, f"{name} is not in docs/columns.md"


@pytest.fixture(scope="module")
def robustness():
    return rb.run(
        rb.load(
            {"trials": 2, "targets": 2, "conditions": ["VSVD"], "modes": ["open"], "perturbations": {"nominal": {}}}
        ),
        None,
        Local(),
    )


def test_robustness_gives_net_and_per_movement_energies(robustness):
    s, m = robustness.summary.iloc[0], robustness.movements
    assert s["E_net_mean"] == pytest.approx(s["E_in_pos_mean"] - s["E_rege_mean"])
    assert s["movements"] == len(m) == 4 and s["trials"] == 2
    for e in ("E_in", "E_in_pos", "E_rege"):
        assert s[f"{e}_per_movement"] == pytest.approx(m[e].mean())
        assert s[f"{e}_mean"] == pytest.approx(m.groupby("trial")[e].sum().mean())
    assert s["arrived_share"] == pytest.approx(m["arrived"].mean())


def test_the_api_frames_carry_their_units(robustness):
    setup = rd.ReachSetup.default()
    traj = rd.simulate(setup, np.zeros((setup["task.steps"], 3))).to_frame()
    assert traj.attrs["units"]["qdot"] == "rad/s" and traj.attrs["units"]["E_rege"] == "J"
    assert "joint speed" in traj.attrs["columns"]["qdot"]
    assert rd.plan(setup, "VSVD", target=0.5).to_frame().attrs["units"]["u3"] == "1"
    r = rd.reach(setup, ["VSFD", "VSVD"], trials=1, targets=1)
    assert r.to_frame().attrs["units"]["E_in_pos"] == "J" and r.to_frame().attrs["units"]["condition"] == "—"
    assert r.table1().attrs["units"]["E_net_per_movement"] == "J"
    assert rd.pendulum(rd.PendulumSetup.default()).table.attrs["units"]["E_rege"] == "J"
    assert rd.circuit_test(rd.CircuitSetup.default(), reps=2).table.attrs["table"] == "circuit_test.csv"
    assert robustness.summary.attrs["table"] == "robustness.parquet"
    assert robustness.summary.attrs["units"]["overshoot_mean"] == "rad²·s"
    e = en.run(
        en.load(
            {
                "trials": 1,
                "targets": 1,
                "conditions": ["VSVD"],
                "variants": ["paper"],
                "modes": ["open"],
                "perturbations": {"nominal": {}},
            }
        ),
        None,
        Local(),
    )
    assert e.table.attrs["table"] == "energy.parquet" and e.table.attrs["units"]["weight"] == "1/J"
    assert list(e.table.columns) == schema.table("energy.parquet").names
