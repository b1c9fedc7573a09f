"""One table schema per output: docs/columns.md is generated from it, the binding's
records carry exactly its columns, and a value outside a column's type or physical range
makes a table damaged."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import regendamp as rd
from regendamp import _core, schema
from regendamp.experiments import reach

ROOT = Path(__file__).resolve().parents[1]
TINY = rd.ReachSetup.default().replace({"task.steps": 5})


def test_columns_md_is_generated_from_the_schema():
    assert (ROOT / "docs" / "columns.md").read_text() == schema.markdown(), (
        "run `python -m regendamp.schema > docs/columns.md`"
    )


def test_no_column_name_carries_a_unit():
    for t in schema.TABLES.values():
        for c in t.columns:
            assert not c.name.endswith(("_s", "_ms", "_J", "_rad", "_rad2s", "_W")), (t.name, c.name)


def test_the_binding_gives_exactly_the_schema_columns():
    arr = np.array([[0.5, -0.3]])
    (r,) = _core.reach_run(TINY, "VSVD", arr, 1)
    movement = set(reach.MOVEMENTS.names[2:])
    trajectory = set(reach.TRAJECTORIES.names[2:])
    assert movement <= set(r) and trajectory <= set(r)
    assert set(r) - movement - trajectory == {"steps"}
    moves, traj = reach._trial_tables(0, r)
    reach.MOVEMENTS.check(moves, context={"duration": 0.1})
    reach.TRAJECTORIES.check(traj, context={"duration": 0.1})
    (p,) = _core.pendulum_run([rd.PendulumSetup.default()], ["fixed"], 1)
    assert {c.name for c in schema.PENDULUM_METRICS} <= set(p)


def _moves():
    return rd.reach(TINY, "VSVD", trials=1, targets=2).movements


@pytest.mark.parametrize(
    "damage, needle",
    [
        (lambda m: m.assign(settling_time=9.99), "settling_time holds 9.99 s, above its range"),
        (lambda m: m.assign(E_in_pos=np.nan), "E_in_pos has empty or NaN cells"),
        (lambda m: m.assign(status="banana"), "status holds 'banana'"),
        (lambda m: m.assign(trial=0.5), "trial must hold integers"),
        (lambda m: m.assign(E_rege="x"), "E_rege must hold numbers"),
        (lambda m: m.assign(settled=1.0), "settled must hold True/False"),
        (lambda m: m.drop(columns="J"), "lacks J"),
        (lambda m: m.assign(extra=1), "unknown column"),
        (lambda m: m[list(reversed(m.columns))], "out of order"),
        (lambda m: m.assign(E_in=np.inf), "infinite"),
    ],
)
def test_a_value_outside_the_schema_is_damage(damage, needle):
    t = schema.table("reach_VSVD_movements.csv")
    m = _moves()
    t.check(m, context={"duration": 0.1})
    with pytest.raises(rd.DamagedTable, match=needle):
        t.check(damage(m), context={"duration": 0.1})
    with pytest.raises(rd.DamagedTable, match=r"2 rows; 3 expected"):
        t.check(m, rows=3)


def test_every_manifest_records_units_from_the_schema(tmp_path):
    res = rd.reach(TINY, "FSVD", trials=1, targets=2)
    res.save(tmp_path)
    meta = pd.read_json(tmp_path / "reach_FSVD.json", typ="series")
    assert meta["units"]["reach_FSVD_movements.csv"] == schema.units("reach_FSVD_movements.csv")
    assert meta["key"] and meta["files"]["reach_FSVD_trials.csv"]["rows"] == 1


def test_compact_numbers():
    assert [schema.compact(x) for x in (1e300, 0.000123456, 25.3, 0.0, 12, 1e6)] == [
        "1e+300",
        "0.0001235",
        "25.3",
        "0",
        "12",
        "1e+06",
    ]
