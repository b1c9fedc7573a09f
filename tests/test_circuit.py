"""The circuit test: the rig's ideal limit, the command end to end, and bad input."""

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import regendamp as rd
from regendamp.cli import app
from regendamp.experiments import circuit

runner = CliRunner()
QUIET = {"rig.noise_rel": 0.0, "rig.noise_abs": 0.0}


def test_fast_switching_limit_reproduces_the_ideal_averages():
    setup = rd.CircuitSetup.default().replace({"rig.pwm_hz": 20000.0, "rig.inductance": 1e-7, **QUIET, "sweep.reps": 2})
    res = rd.circuit_test(setup)
    t = res.table
    assert list(t.columns) == circuit.TABLE.names and len(t) == len(setup["sweep.u"])
    assert res.raw["d_hat"].shape == (len(t), 2)
    on = t["u"] > 0
    np.testing.assert_allclose(t.loc[on, "d_hat_mean"], t.loc[on, "d_theory"], rtol=2e-3)
    np.testing.assert_allclose(t["P0_true_mean"], t["P0_theory"], rtol=3e-3, atol=1e-9)
    reg = t[(t["u"] > 0) & (t["u"] <= 0.5)]
    a_d2 = t["P0_theory"].max()  # alpha·d2_bar, the peak at u_r
    np.testing.assert_allclose(reg["P0_hat_mean"], a_d2 * reg["D_r"] ** 2, rtol=4e-3)
    hyb = t[t["u"] > 0.5]
    np.testing.assert_allclose(hyb["P0_hat_mean"], a_d2 * (1 - hyb["D_d"]) ** 2, rtol=4e-3, atol=1e-9)


def test_large_inductance_moves_the_measurement_away_from_theory():
    setup = rd.CircuitSetup.default().replace({"rig.inductance": 0.1, **QUIET, "sweep.u": [0.2]})
    t = rd.circuit_test(setup, reps=1).table
    assert list(t["u"]) == [0.2]
    assert t["d_hat_mean"].iloc[0] < 0.6 * t["d_theory"].iloc[0]


def test_command_end_to_end(out):
    r = runner.invoke(app, ["circuit-test", "--reps", "3", "--seed", "7", "--out", str(out)])
    assert r.exit_code == 0, r.output
    df = pd.read_csv(out / "circuit_test.csv")
    assert list(df.columns) == circuit.TABLE.names
    assert len(df) == 11
    assert (out / "circuit_test.png").stat().st_size > 10_000
    meta = json.loads((out / "circuit_test.json").read_text())
    assert meta["seed"] == 7 and meta["setup"]["sweep"]["reps"] == 3
    assert rd.CircuitSetup.from_dict(meta["setup"]) == rd.CircuitSetup.default().replace(
        {"sweep.reps": 3, "sweep.seed": 7}
    )
    assert meta["regendamp_version"] and meta["build_profile"] in ("release", "debug")
    # Same seed, same numbers; another seed, other noise.
    again = out.parent / "again"
    runner.invoke(app, ["circuit-test", "--reps", "3", "--seed", "7", "--out", str(again)])
    pd.testing.assert_frame_equal(df, pd.read_csv(again / "circuit_test.csv"))
    other = out.parent / "other"
    runner.invoke(app, ["circuit-test", "--reps", "3", "--seed", "8", "--out", str(other)])
    assert not df["d_hat_mean"].equals(pd.read_csv(other / "circuit_test.csv")["d_hat_mean"])
    # The library call: the same table (up to the CSV's round trip), and the same files.
    res = rd.circuit_test(rd.CircuitSetup.default(), reps=3, seed=7)
    pd.testing.assert_frame_equal(res.table, df, check_exact=False, rtol=1e-15, atol=0)
    lib = out.parent / "lib"
    res.save(lib)
    pd.testing.assert_frame_equal(df, pd.read_csv(lib / "circuit_test.csv"))


@pytest.mark.parametrize(
    "args, code, message",
    [
        (["--reps", "0"], 2, "reps"),
        (["--pwm-hz", "-490"], 2, "pwm-hz"),
        (["--pwm-hz", "nan"], 2, "finite"),
        (["--inductance", "inf"], 2, "finite"),
        (["--frobnicate"], 2, "No such option"),
        (["--noise-rel", "-1"], 2, "noise-rel"),
    ],
)
def test_bad_input_gives_a_clear_message_and_no_files(out, args, code, message):
    r = runner.invoke(app, ["circuit-test", "--out", str(out), *args])
    assert r.exit_code == code
    assert message in r.output
    assert not out.exists() or not any(out.iterdir())


def test_unwritable_output_folder(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = runner.invoke(app, ["circuit-test", "--reps", "1", "--out", str(blocker / "sub")])
    assert r.exit_code == 1
    assert "error" in r.output and "output" in r.output
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        import os

        if os.access(ro, os.W_OK):  # root ignores permissions: nothing to test there
            pytest.skip("running as root: a read-only folder is still writable")
        r = runner.invoke(app, ["circuit-test", "--reps", "1", "--out", str(ro)])
        assert r.exit_code == 1 and "cannot write" in r.output
        assert not any(ro.iterdir())
    finally:
        ro.chmod(0o700)


def test_config_file_flag(tmp_path, out):
    cfgfile = tmp_path / "rig.toml"
    cfgfile.write_text("[sweep]\nu = [0.0, 0.5, 1.0]\nreps = 2\n")
    r = runner.invoke(app, ["circuit-test", "--config", str(cfgfile), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert len(pd.read_csv(out / "circuit_test.csv")) == 3
    bad = tmp_path / "bad.toml"
    bad.write_text("[rig]\npwm = 3\n")
    r = runner.invoke(app, ["circuit-test", "--config", str(bad), "--out", str(out / "x")])
    assert r.exit_code == 1 and "rig.pwm: unknown field" in r.output
    assert not (out / "x").exists()
    with pytest.raises(rd.ConfigError, match=r"^rig\.pwm: unknown field"):
        rd.CircuitSetup.from_toml(bad)
    assert rd.CircuitSetup.from_toml(cfgfile).differences() == [
        ("sweep.reps", 2, 10),
        ("sweep.u", [0.0, 0.5, 1.0], rd.CircuitSetup.default()["sweep.u"]),
    ]


def test_result_files_are_readable_by_others(out):
    import os
    import stat

    r = runner.invoke(app, ["circuit-test", "--reps", "1", "--out", str(out)])
    assert r.exit_code == 0
    mask = os.umask(0)
    os.umask(mask)
    for p in out.iterdir():
        assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~mask, p
