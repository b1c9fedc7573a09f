"""The studies' figures are fit for a slide: no two labels overlap at the size they are
written, a title names the study and its design, energies say what they are per, a
movement that did not arrive is marked, and a robustness figure has its difference row."""

import numpy as np
import pandas as pd
import pytest
from matplotlib.text import Text

from regendamp import plots
from regendamp.executors import Local
from regendamp.plots import studies as figures
from regendamp.studies import robustness as rb


@pytest.fixture
def drawn(monkeypatch):
    """The figures drawn, kept open instead of saved: `drawn[-1]` is the last one."""
    figs = []

    def keep(fig, path, tight_bbox=False):
        fig.canvas.draw()
        figs.append(fig)

    monkeypatch.setattr(figures, "_finish", keep)
    return figs


def _texts(fig):
    """Every visible, non-empty text of the figure but tick labels, with its box."""
    out, seen = [], set()
    renderer = fig.canvas.get_renderer()
    ticks = {id(t) for ax in fig.axes for t in ax.get_xticklabels() + ax.get_yticklabels()}
    for t in fig.findobj(Text):
        if id(t) in seen or id(t) in ticks or not t.get_visible() or not str(t.get_text()).strip():
            continue
        seen.add(id(t))
        # (an annotation's own extent includes its arrow: the text's alone)
        out.append((t.get_text(), Text.get_window_extent(t, renderer)))
    return out


def _overlaps(fig):
    texts = _texts(fig)
    return [
        (a, b)
        for i, (a, ba) in enumerate(texts)
        for b, bb in texts[i + 1 :]
        if ba.overlaps(bb) and ba.width > 0 and bb.width > 0
    ]


@pytest.fixture(scope="module")
def study():
    spec = rb.load(
        {
            "trials": 3,
            "targets": 2,
            "modes": ["open", "mpc"],
            "perturbations": {"nominal": {}, "heavy_link": {"execution.plant_scale.inertia": 1.5}},
        }
    )
    return rb.run(spec, None, Local())


def test_the_robustness_figure_is_legible_and_shows_the_difference(study, drawn):
    study.plot("unused.png")
    fig = drawn[-1]
    assert not _overlaps(fig), _overlaps(fig)
    assert fig.get_suptitle().startswith("Robustness study, packaged set-up: damper 40:1")
    labels = [ax.get_ylabel() for ax in fig.axes if ax.get_ylabel()]
    assert "net energy\n(J per movement)" in labels
    assert any(lab.startswith("VSVD − VSFD") for lab in labels)  # the difference row
    assert len(fig.axes) == 5 * 2
    legend = fig.legends[0]
    assert "95 % interval" in legend.get_title().get_text()


def test_did_not_arrive_is_marked(study, drawn):
    s = study.summary.copy()
    s.loc[0, "arrived_share"] = 0.0
    s.loc[1, "arrived_share"] = 0.5
    plots.robustness_figure(s, "unused.png")
    legend = [t.get_text() for t in drawn[-1].legends[0].get_texts()]
    assert "none arrived" in legend and "some did not arrive" in legend


def test_the_difference_row_is_the_statistics_layers_comparison(study):
    d = rb.arrival_differences(study.trials)
    assert list(d.columns) == ["perturbation", "mode", "diff", "lo", "hi", "verdict"] and len(d) == 4
    m = study.movements
    g = m[(m["perturbation"] == "nominal") & (m["mode"] == "open")]
    per = g.groupby(["condition", "trial"])["arrival_time"].mean().unstack("condition")
    row = d[(d["perturbation"] == "nominal") & (d["mode"] == "open")].iloc[0]
    assert row["diff"] == pytest.approx((per["VSVD"] - per["VSFD"]).mean())
    assert row["lo"] <= row["diff"] <= row["hi"] and row["verdict"] in ("holds", "tie", "fails")


def test_pareto_labels_do_not_collide(drawn):
    rng = np.random.default_rng(0)
    # Ten designs on a tight front (as damper_design's cluster near 0.4 s), and 30 behind it.
    x = np.linspace(0.40, 0.43, 10)
    front_y = 0.83 - (x - 0.40)
    bx, by = rng.uniform(0.41, 0.6, 30), rng.uniform(0.84, 1.2, 30)
    n = 40
    t = pd.DataFrame(
        {
            "condition": ["VSVD", "VSFD"] * (n // 2),
            "n_d": rng.choice([40.0, 46.7, 53.3], n),
            "r_l": rng.choice([25.3, 40.0, 55.0], n),
            "arrival_time_mean": np.r_[x, bx],
            "E_net_mean": np.r_[front_y, by],
        }
    )
    labels = {"arrival_time_mean": "arrival time (s)", "E_net_mean": "net energy (J per trial)"}
    plots.sweep_pareto_figure(t, "arrival_time_mean", "E_net_mean", ["n_d", "r_l"], labels, "unused.png", "Sweep")
    fig = drawn[-1]
    names = [a.get_text() for a in fig.axes[0].texts if a.get_text().startswith("VS")]
    assert 1 <= len(names) <= figures.PARETO_LABELS
    assert not _overlaps(fig), _overlaps(fig)


def test_axis_labels_say_what_energies_are_per():
    assert plots.quantity_label("E_net_mean", "J") == "net energy E_in_pos − E_rege (J per trial)"
    assert plots.quantity_label("E_net_per_movement", "J") == "net energy E_in_pos − E_rege (J per movement)"
    assert plots.quantity_label("arrival_time_mean", "s") == "arrival time, mean over trials (s)"
    assert plots.quantity_label("damper.circuit.n_d", "1") == "damper.circuit.n_d"


def test_the_energy_figure_is_legible_and_compares_with_the_paper(drawn):
    from regendamp.studies import energy as en

    spec = en.load(
        {
            "trials": 1,
            "targets": 2,
            "conditions": ["VSVD"],
            "variants": ["paper", "positive_work"],
            "modes": ["open"],
            "perturbations": {"nominal": {}, "heavy_link": {"execution.plant_scale.inertia": 1.5}},
        }
    )
    res = en.run(spec, None, Local())
    res.plot("unused.png")
    fig = drawn[-1]
    assert not _overlaps(fig), _overlaps(fig)
    assert fig.get_suptitle().startswith("Energy-cost study, packaged set-up: damper 40:1")
    assert "1 trial × 2 targets" in fig.get_suptitle()
    labels = [ax.get_ylabel() for ax in fig.axes if ax.get_ylabel()]
    assert "net energy vs\npaper (%)" in labels and any("(J per movement)" in lab for lab in labels)
    bars = [p.get_height() for p in fig.axes[-1].patches]
    t = res.table.set_index("variant")
    nominal = t[t["perturbation"] == "nominal"]
    expect = 100 * (nominal.loc["positive_work", "E_net_per_movement"] / nominal.loc["paper", "E_net_per_movement"] - 1)
    assert bars[0] == pytest.approx(expect)


def test_a_wrapped_label_keeps_its_unit_whole():
    from regendamp.plots._style import wrapped

    assert wrapped("positive servo work (J per trial)", 24) == "positive servo work\n(J per trial)"
    assert wrapped("final error (mrad)", 24) == "final error (mrad)"
