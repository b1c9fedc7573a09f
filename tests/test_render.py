"""Markdown rendering of the files' tables and of a user's names (schema.render)."""

import numpy as np
import pandas as pd
import pytest

from regendamp.schema.render import markdown_table, markdown_text, number


@pytest.mark.parametrize(
    ("text", "shown"),
    [
        ("heavy_link", "heavy_link"),  # `_` inside a word opens nothing
        ("µ_link", "µ_link"),
        ("_x_", r"\_x\_"),
        ("snake_", r"snake\_"),
        ("a*b*", r"a\*b\*"),
        ("<b>hi</b>", r"\<b\>hi\</b\>"),
        ("[x](http://e)", r"\[x\](http://e)"),
        ("`code`", r"\`code\`"),
        (r"a\b", r"a\\b"),
        ("~~s~~", r"\~\~s\~\~"),
        ("a|b", r"a\|b"),
        ("R&D", "R&D"),  # no character reference follows
        ("&amp; &#38;", "&amp;amp; &amp;#38;"),
        ("plain text, 1.5 (x)", "plain text, 1.5 (x)"),
    ],
)
def test_markdown_text_renders_as_the_text(text, shown):
    assert markdown_text(text) == shown


def test_markdown_table_formats_numbers_and_escapes_user_columns():
    df = pd.DataFrame(
        {"name": ["*a*", "<b>"], "x_y": [1.23456, np.float64(1e-5)], "n": [3, 4], "ok": ["**fails**", "x"]}
    )
    assert markdown_table(df, escape=["name"]).splitlines() == [
        "| name | x_y | n | ok |",
        "|---|---|---|---|",
        r"| \*a\* | 1.235 | 3 | **fails** |",
        r"| \<b\> | 1.00e-05 | 4 | x |",
    ]
    assert markdown_table(df).splitlines()[2] == "| *a* | 1.235 | 3 | **fails** |"
    assert markdown_table(df[["name", "x_y"]], fmt=lambda v: f"{v:.1f}").splitlines()[2] == "| *a* | 1.2 |"
    assert number(float("nan")) == "—" and number(0.0) == "0.000" and number(0.5, 1) == "0.5"
