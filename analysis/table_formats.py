"""Table 1 as CSV, Markdown and LaTeX; missing values read "not computable", never 0."""

from __future__ import annotations

import pandas as pd

from cocotasks.text_tables import latex_table, markdown_table

NOT_COMPUTABLE = "not computable"
HEADERS = {
    "task": "Task", "name": "Name", "selected_categories": "Selected categories",
    "objects_of_selected_categories": "Objects of selected categories", "objects_chosen": "Objects chosen",
    "intra_class_differentiations": "Intra-class differentiations",
    "annotation_consistency": "Annotation consistency", "fleiss_kappa": "Fleiss' κ",
    "krippendorff_alpha": "Krippendorff's α",
}

def cell(value: object, digits: int = 3) -> str:
    """One value as text: floats with ``digits`` decimals, missing as ``not computable``."""
    if value is None or value is pd.NA or (isinstance(value, float) and value != value):
        return NOT_COMPUTABLE
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def to_csv(table: pd.DataFrame) -> str:
    """CSV with the snake_case column names; floats to 4 decimals."""
    return table.to_csv(index=False, na_rep=NOT_COMPUTABLE, float_format="%.4f", lineterminator="\n")


def _left_columns(table: pd.DataFrame) -> int:
    return sum(c in ("task", "name") for c in table.columns)


def _rows(table: pd.DataFrame) -> list[list[str]]:
    return [[cell(v) for v in row] for row in table.astype(object).itertuples(index=False)]


def to_markdown(table: pd.DataFrame, notes: list[str] | None = None) -> str:
    """A GitHub-flavoured Markdown table, numbers right-aligned, with notes as a list below."""
    text = markdown_table([HEADERS.get(c, c) for c in table.columns], _rows(table), _left_columns(table))
    return text + "".join(["\n"] + [f"- {note}\n" for note in notes]) if notes else text


def to_latex(table: pd.DataFrame) -> str:
    """A ``tabular`` (booktabs rules) ready to ``\\input``; the overall row below a mid rule."""
    rows = _rows(table)
    return latex_table([HEADERS.get(c, c) for c in table.columns], rows, _left_columns(table),
                       rule_before={i for i, row in enumerate(rows) if row[0] == "overall"})
