"""Figures (matplotlib, Agg backend): the paper's figures from our result tables and the
studies' figures, in one style (`_style`).

Every figure function takes a `path` that is either one path (written as PNG) or a dict
`{format: path}`, e.g. `{"png": p1, "pdf": p2, "svg": p3}`: the same figure is saved once
per entry, in the format named by the key (PNG at 150 dpi; PDF and SVG as vector
graphics).
"""

from ._style import CASE_STYLE, CONDITION_STYLE, OKABE_ITO, STYLE, quantity_label
from .paper import circuit_figure, multireach_figure, pendulum_figure, radar_figure, strategies_figure, sweep_figure
from .studies import (
    energy_figure,
    robustness_figure,
    sweep_heatmap_figure,
    sweep_lines_figure,
    sweep_pareto_figure,
    tradeoff_figure,
)

__all__ = [
    "CASE_STYLE",
    "CONDITION_STYLE",
    "OKABE_ITO",
    "STYLE",
    "circuit_figure",
    "energy_figure",
    "multireach_figure",
    "pendulum_figure",
    "quantity_label",
    "radar_figure",
    "robustness_figure",
    "strategies_figure",
    "sweep_figure",
    "sweep_heatmap_figure",
    "sweep_lines_figure",
    "sweep_pareto_figure",
    "tradeoff_figure",
]
