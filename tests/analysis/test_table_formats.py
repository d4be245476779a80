"""Rendering of Table 1: missing values as "not computable", LaTeX escaping, CSV round trip."""

from __future__ import annotations

import io

import pandas as pd

from cocotasks.analysis.table_formats import NOT_COMPUTABLE, cell, to_csv, to_latex, to_markdown
from cocotasks.text_tables import latex_escape


def _table() -> pd.DataFrame:
    return pd.DataFrame({
        "task": [1, "overall"], "name": ["50% & more_x", "all tasks"],
        "objects_chosen": pd.array([3, pd.NA], dtype="Int64"),
        "fleiss_kappa": pd.array([0.55, pd.NA], dtype="Float64"),
    })


def test_cells():
    assert cell(pd.NA) == cell(float("nan")) == cell(None) == NOT_COMPUTABLE
    assert (cell(0.12345), cell(0), cell("a")) == ("0.123", "0", "a")


def test_markdown_and_csv_never_write_zero_for_missing():
    md = to_markdown(_table(), ["a note"])
    assert "| overall | all tasks | not computable | not computable |" in md and md.endswith("- a note\n")
    back = pd.read_csv(io.StringIO(to_csv(_table())), keep_default_na=False)
    assert back.loc[1, "objects_chosen"] == NOT_COMPUTABLE and back.loc[0, "fleiss_kappa"] == "0.5500"


def test_latex_escapes_and_separates_overall():
    tex = to_latex(_table())
    assert r"50\% \& more\_x" in tex
    lines = tex.splitlines()
    assert lines[0] == r"\begin{tabular}{llrr}" and lines[lines.index(r"\midrule", 4) + 1].startswith("overall")
    assert latex_escape("a{b}~") == r"a\{b\}\textasciitilde{}"
