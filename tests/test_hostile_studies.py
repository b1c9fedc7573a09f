"""The second hostile trial's surfaces, generated: study files (sweeps, robustness studies,
report files), target tables and cache entries. Every case either works or is refused
with one of the project's errors, on one line, naming where; nothing else escapes, and a
cache entry is used only when it is exactly what was stored (≈ 7 000 examples)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import regendamp as rd
from regendamp.cache import Cache
from regendamp.experiments import reach
from regendamp.experiments import targets as targets_mod
from regendamp.studies import files
from regendamp.studies import robustness as rb
from regendamp.studies import sweep as sw

HYPO = dict(deadline=None, suppress_health_check=list(HealthCheck), database=None)

scalar = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**66), 2**66),
    st.booleans(),
    st.text(max_size=6),
    st.sampled_from(["all", "VSVD", "vsfd", "FSFD", "linear", "open", "mpc", "grid", "random", "reach"]),
)
value = st.recursive(
    st.one_of(scalar, st.none()),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=5), inner, max_size=3)),
    max_leaves=8,
)
FIELD_PATHS = ["damper.circuit.n_d", "weights.w3", "plant.inertia", "task.steps", "targets.seed", "damper.u_r", "x.y"]
field = st.fixed_dictionaries(
    {"path": st.one_of(st.sampled_from(FIELD_PATHS), value)},
    optional={
        "values": st.one_of(
            st.lists(st.one_of(st.floats(0.001, 100), st.sampled_from([40.0, "linear", 3])), max_size=4), value
        ),
        "linspace": st.one_of(st.lists(st.one_of(st.floats(-10, 100), st.integers(0, 5)), max_size=4), value),
        "logspace": st.lists(st.floats(-1, 100), min_size=3, max_size=3),
        "range": st.one_of(st.lists(st.floats(0.001, 0.01), min_size=2, max_size=2), value),
        "step": value,
    },
)
sweep_file = st.fixed_dictionaries(
    {"experiment": st.one_of(st.sampled_from(["reach", "pendulum", "circuit-test"]), value)},
    optional={
        "fields": st.one_of(st.lists(field, max_size=3), value),
        "conditions": st.one_of(
            st.lists(st.sampled_from(["VSVD", "vsfd", "all", "XX", "hybrid", "rig"]), max_size=3), value
        ),
        "design": st.one_of(
            st.fixed_dictionaries(
                {},
                optional={
                    "kind": st.sampled_from(["grid", "random", "latin_hypercube", "other"]),
                    "n": st.one_of(st.integers(-2, 50), value),
                    "seed": st.one_of(st.integers(-1, 5), value),
                },
            ),
            value,
        ),
        "trials": st.one_of(st.integers(-1, 2), value),
        "targets": st.one_of(st.integers(-1, 2), value),
        "seed": st.one_of(st.integers(-1, 3), value),
        "base": st.one_of(st.just("packaged"), st.just("missing.toml"), value),
        "description": value,
        "colour": value,
    },
)


def _one_line_error(exc: BaseException) -> None:
    assert isinstance(exc, rd.RegenError), type(exc)
    text = str(exc)
    assert text.strip() and text.isprintable() and "Traceback" not in text, repr(text)
    assert len(text) < 2000, text[:200]


@settings(max_examples=2500, **HYPO)
@given(data=sweep_file)
def test_hypothesis_sweep_files(data):
    try:
        s = sw.load(data)
    except Exception as exc:
        _one_line_error(exc)
        return
    assert 1 <= len(s.points) <= files.MAX_POINTS
    assert s.conditions and all(c in s.experiment.conditions for c in s.conditions)
    for p in s.points[:3]:
        assert set(p.labels) == set(s.fields)


robustness_file = st.fixed_dictionaries(
    {},
    optional={
        "perturbations": st.one_of(
            st.dictionaries(
                st.text(min_size=1, max_size=6),
                st.dictionaries(
                    st.sampled_from(
                        [
                            "execution.plant_scale.inertia",
                            "execution.damper_scale.k_t",
                            "execution.plant.kappa",
                            "execution.disturbance.pulses",
                            "plant.mass",
                            "execution.mode",
                        ]
                    ),
                    value,
                    max_size=2,
                ),
                max_size=3,
            ),
            value,
        ),
        "modes": st.one_of(st.lists(st.sampled_from(["open", "gains", "mpc", "closed"]), max_size=4), value),
        "conditions": st.one_of(st.lists(st.sampled_from(["VSVD", "FSFD", "all", "XX"]), max_size=3), value),
        "trials": st.one_of(st.integers(-1, 3), value),
        "targets": st.one_of(st.integers(-1, 3), value),
        "seed": st.one_of(st.integers(-1, 3), value),
        "base": st.one_of(st.just("packaged"), value),
        "typo": value,
    },
)


@settings(max_examples=1500, **HYPO)
@given(data=robustness_file)
@example(data={"perturbations": {"\n": None}})  # found by a longer run: the key is quoted
def test_hypothesis_robustness_files(data):
    try:
        r = rb.load(data)
    except Exception as exc:
        _one_line_error(exc)
        return
    assert len(r.points) == len(r.spec.perturbations) * len(r.spec.modes)
    assert len({(p.labels["perturbation"], p.labels["mode"]) for p in r.points}) == len(r.points)


@settings(max_examples=600, **HYPO)
@given(data=st.dictionaries(st.sampled_from(["reach", "pendulum", "circuit_test", "x"]), value, max_size=3))
def test_hypothesis_report_files(data, tmp_path_factory):
    try:
        files.parse(files.ReportFile, data, "report file r.toml")
    except Exception as exc:
        _one_line_error(exc)


SETUP = rd.ReachSetup.default()
target_rows = st.lists(
    st.tuples(
        st.one_of(st.integers(-1, 3), st.floats(-1, 3), st.booleans()),
        st.one_of(st.integers(-1, 4), st.floats(0, 4)),
        st.one_of(st.floats(-1.2, 1.2), st.sampled_from([math.nan, math.inf, "x", 2.0])),
    ),
    max_size=12,
)


@settings(max_examples=1500, **HYPO)
@given(rows=target_rows, shuffle=st.randoms(use_true_random=False), drop=st.sampled_from([None, "trial", "target"]))
def test_hypothesis_target_tables(rows, shuffle, drop):
    df = pd.DataFrame(rows, columns=["trial", "movement", "target"])
    if drop:
        df = df.drop(columns=drop)
    if len(df):
        df = df.sample(frac=1.0, random_state=shuffle.randint(0, 2**31))
    try:
        t = targets_mod.check_targets(df, SETUP)
    except Exception as exc:
        _one_line_error(exc)
        return
    # A valid table: sorted, every trial with movements 0…n−1 once each, targets in bounds.
    assert list(t.columns) == ["trial", "movement", "target"]
    arr = reach.targets_array(t)
    assert (
        arr.size == len(t)
        and (t.groupby("trial")["movement"].apply(list) == [list(range(arr.shape[1]))] * arr.shape[0]).all()
    )
    lo, hi = SETUP["bounds.u1"]
    assert ((t["target"] >= lo) & (t["target"] <= hi)).all()
    assert t.equals(t.sort_values(["trial", "movement"]).reset_index(drop=True))


frames = st.builds(
    lambda n, a, text: pd.DataFrame({"a": np.asarray(a[:n], dtype=float), "error": [text] * n}),
    st.integers(0, 5),
    st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=5, max_size=5),
    st.one_of(st.none(), st.text(max_size=4)),
)


@settings(max_examples=1200, **HYPO)
@given(
    df=frames,
    damage=st.sampled_from(["none", "rows", "value", "column", "key", "bytes", "empty file", "metadata"]),
)
def test_hypothesis_cache_entries(tmp_path_factory, df, damage):
    import pyarrow as pa
    import pyarrow.parquet as pq

    cache = Cache(tmp_path_factory.mktemp("c") / "t")
    cache.save("k", df)
    p = cache.folder / "k.parquet"
    t = pq.read_table(p)
    meta = t.schema.metadata
    changed = df.copy()
    if damage == "rows" and len(df):
        changed = df.iloc[:-1]
    elif damage == "value" and len(df):
        changed.loc[changed.index[0], "a"] = changed["a"].iloc[0] + 1.0
    elif damage == "column":
        changed = df.drop(columns="a")
    if damage in ("rows", "value", "column") and not changed.equals(df):
        pq.write_table(pa.Table.from_pandas(changed, preserve_index=False).replace_schema_metadata(meta), p)
    elif damage == "key":
        cache.save("other", df)
        (cache.folder / "other.parquet").replace(p)
    elif damage == "bytes":
        b = p.read_bytes()
        p.write_bytes(b[: len(b) // 2])
    elif damage == "empty file":
        p.write_bytes(b"")
    elif damage == "metadata":
        pq.write_table(t.replace_schema_metadata({}), p)
    got = cache.load("k")
    intact = damage == "none" or (damage in ("rows", "value") and (len(df) == 0 or changed.equals(df)))
    if intact:
        assert got is not None
        pd.testing.assert_frame_equal(got.reset_index(drop=True), df.reset_index(drop=True), check_dtype=False)
    else:
        assert got is None and not p.exists()


@pytest.mark.parametrize(
    "data, needle",
    [
        ({"experiment": "reach", "fields": "damper.circuit.n_d"}, "fields: Input should be a valid list"),
        ({"experiment": "reach", "fields": [{"path": "weights.w3", "values": "500"}]}, r"fields\[0\]\.values"),
        (
            {"experiment": "reach", "fields": [{"path": "solver.smoothing", "values": [0.1, [1.0, 0.0]]}]},
            r"fields\[0\]\.values: item 1 must be a number, a string or a boolean, not a list$",
        ),
        (
            {"experiment": "reach", "conditions": "VSVD", "fields": [{"path": "weights.w3", "values": [1.0]}]},
            "conditions",
        ),
        ({"experiment": "reach", "base": 5, "fields": [{"path": "weights.w3", "values": [1.0]}]}, "base"),
        (
            {"experiment": "reach", "fields": [{"path": "weights.w3", "linspace": [1, 10, 1e300]}]},
            r"integer n in \[1, 10000\]",
        ),
        ({"experiment": "reach", "fields": [{"path": "weights.w3", "linspace": [1, 2, 2000]}] * 1}, None),
        (
            {"experiment": "reach", "fields": [{"path": f"weights.w{i}", "linspace": [1, 2, 200]} for i in (1, 2)]},
            "the grid's 200 values of weights.w1 × 200 values of weights.w2 = 40,000 points; at most 20,000",
        ),
    ],
)
def test_study_file_shapes_are_named(data, needle):
    if needle is None:
        assert len(sw.load(data).points) == 2000
        return
    with pytest.raises(rd.ConfigError, match=needle):
        sw.load(data)


@pytest.mark.parametrize(
    "data, needle",
    [
        ({"perturbations": {"a": {}}, "modes": 5}, "modes"),
        ({"perturbations": {"a": {}}, "modes": ["open", "open"]}, "a mode is listed twice"),
        ({"perturbations": 5}, "perturbations"),
        ({"perturbations": {"a": {}}, "conditions": ["all"]}, None),
        ({"perturbations": {"a": {"execution.plant.mass": 1.0}}}, r"point 0 \(perturbation = a, mode = open\).*mass"),
        # A name heads Markdown table rows and file entries; a path is dotted, printable text.
        ({"perturbations": {"a|b": {}}}, r"perturbation name 'a\|b' must be printable text of 1 to 80"),
        ({"perturbations": {"c\nd": {}}}, r"perturbation name 'c\\nd' must be printable"),
        ({"perturbations": {" ": {}}}, r"perturbation name ' ' must be printable"),
        ({"perturbations": {"x" * 81: {}}}, r"perturbation name 'x{79}…' must be printable"),
        ({"perturbations": {"a": {"": 1}}}, r"perturbation 'a' sets '': not a dotted field path"),
        (
            {"perturbations": {"a": {"execution.plant_scale.\ninertia": 1}}},
            r"sets 'execution.plant_scale.\\ninertia': not a",
        ),
        # The file's own keys are named, even when spelt like pydantic's union members.
        ({"perturbations": {"a": {}}, "list": 1}, r"^robustness study: list: unknown key$"),
        ({"perturbations": {"a": {}}, "foo[1]": 1}, r"^robustness study: foo\[1\]: unknown key$"),
        ({"perturbations": {"a": {}}, "\x1b[2J": 1}, r"^robustness study: '\\x1b\[2J': unknown key$"),
        # Names that would look alike in the tables: spaces at an end, two encodings of one text.
        ({"perturbations": {"lead ": {}}}, r"perturbation name 'lead ' must be .* without spaces at either end"),
        ({"perturbations": {"café": {}, "cafe\u0301": {}}}, "two perturbation names are the same text"),
    ],
)
def test_robustness_file_shapes_are_named(data, needle):
    if needle is None:
        assert rb.load(data).conditions == rd.CONDITIONS
        return
    with pytest.raises(rd.ConfigError, match=needle):
        rb.load(data)


def test_a_report_experiment_of_the_wrong_kind_names_its_file(tmp_path):
    from regendamp import report

    (tmp_path / "p.toml").write_text("[plant]\nm = 1.0\n")
    (tmp_path / "r.toml").write_text('reach = "p.toml"\n')
    with pytest.raises(rd.ConfigError, match=r"report file .*r.toml: reach = 'p.toml': plant.m: unknown field"):
        report.load_config(tmp_path / "r.toml")


def test_a_report_names_its_set_ups_as_a_study_base_does(tmp_path):
    """`packaged`, a packaged cost variant (reach only) and a file, each as in `base`."""
    from regendamp import report
    from regendamp.studies import files

    (tmp_path / "r.toml").write_text('reach = "both"\npendulum = "packaged"\ncircuit_test = "packaged"\n')
    rs, ps, cs = report.load_config(tmp_path / "r.toml")
    assert rs == files.variant("both") and rs != rd.ReachSetup.default()
    assert ps == rd.PendulumSetup.default() and cs == rd.CircuitSetup.default()
    (tmp_path / "r.toml").write_text('pendulum = "both"\n')
    with pytest.raises(rd.ConfigError, match=r"report file .*r.toml: pendulum = 'both': .*both"):
        report.load_config(tmp_path / "r.toml")


@pytest.mark.parametrize(
    ("line", "message"),
    [
        (
            "reach = 5",
            "reach: must be a table of set-up fields or the name of an experiment file, not an integer (got 5)",
        ),
        (
            "pendulum = true",
            "pendulum: must be a table of set-up fields or the name of an experiment file, not a boolean (got true)",
        ),
        ("reach = [1]", "reach: must be a table of set-up fields or the name of an experiment file, not an array"),
        ('reach = "nowhere.toml"', "reach = 'nowhere.toml': cannot read set-up file"),
        ("reach = 5.5", "experiment file, not a float (got 5.5)"),
        ('circuit_test = " "', "experiment file, not an empty name (got ' ')"),
    ],
)
def test_a_report_section_of_the_wrong_type_says_what_it_takes(tmp_path, line, message):
    """pydantic named the union's last member ("Input should be a valid string")."""
    from regendamp import report

    (tmp_path / "r.toml").write_text(line + "\n")
    with pytest.raises(rd.ConfigError) as e:
        report.load_config(tmp_path / "r.toml")
    assert message in str(e.value)


def test_a_bad_field_in_a_study_base_is_named_without_calling_the_file_foreign(tmp_path):
    (tmp_path / "base.toml").write_text("[plant]\nkappa = -1.0\n")
    (tmp_path / "s.toml").write_text('base = "base.toml"\n[perturbations.nominal]\n')
    with pytest.raises(rd.ConfigError) as e:
        rb.load(tmp_path / "s.toml")
    assert str(e.value).endswith("s.toml: base = 'base.toml': plant.kappa = -1: must be > 0"), str(e.value)


def test_unquoted_dotted_keys_of_a_perturbation_are_its_fields():
    """TOML reads `execution.plant_scale.inertia = 1.25` unquoted as nested tables."""
    nested = rb.load({"perturbations": {"x": {"execution": {"plant_scale": {"inertia": 1.25}}}}})
    dotted = rb.load({"perturbations": {"x": {"execution.plant_scale.inertia": 1.25}}})
    assert [p.setup for p in nested.points] == [p.setup for p in dotted.points]
    assert nested.points[0].setup["execution.plant_scale.inertia"] == 1.25
    with pytest.raises(rd.ConfigError, match=r"sets execution\.mode: list the modes in modes instead"):
        rb.load({"perturbations": {"x": {"execution": {"mode": "mpc"}}}})


def test_target_table_messages_name_ids_as_integers_and_an_empty_table_as_empty(tmp_path):
    dup = pd.DataFrame({"trial": [0, 0], "movement": [1, 1], "target": [0.1, 0.2]})
    with pytest.raises(rd.InvalidInput, match=r"trial 0 lists movement 1 twice$"):
        targets_mod.check_targets(dup)
    (tmp_path / "t.csv").write_text("trial,movement,target\n")  # a header only: no types
    with pytest.raises(rd.InvalidInput, match="holds no targets"):
        targets_mod.check_targets(pd.read_csv(tmp_path / "t.csv"))
