"""Table 1 as CSV, Markdown and LaTeX; missing values read "not computable", never 0."""

from __future__ import annotations

import pandas as pd

from cocotasks.text_tables import latex_escape, markdown_table

NOT_COMPUTABLE = "not computable"
HEADERS = {
    "task": "Task", "name": "Name", "selected_categories": "Selected categories",
    "objects_of_selected_categories": "Objects of selected categories", "objects_chosen": "Objects chosen",
    "intra_class_differentiations": "Intra-class differentiations",
    "annotation_consistency": "Annotation consistency", "fleiss_kappa": "Fleiss' κ",
    "krippendorff_alpha": "Krippendorff's α",
}
LATEX_HEADERS = {**HEADERS, "fleiss_kappa": r"Fleiss' $\kappa$", "krippendorff_alpha": r"Krippendorff's $\alpha$"}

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


def _rows(table: pd.DataFrame) -> list[list[str]]:
    return [[cell(v) for v in row] for row in table.astype(object).itertuples(index=False)]


def to_markdown(table: pd.DataFrame, notes: list[str] | None = None) -> str:
    """A GitHub-flavoured Markdown table, numbers right-aligned, with notes as a list below."""
    left = sum(c in ("task", "name") for c in table.columns)
    text = markdown_table([HEADERS.get(c, c) for c in table.columns], _rows(table), left)
    return text + "".join(["\n"] + [f"- {note}\n" for note in notes]) if notes else text


def to_latex(table: pd.DataFrame) -> str:
    """A ``tabular`` (booktabs rules) ready to ``\\input``; the overall row below a mid rule."""
    spec = "".join("l" if c in ("task", "name") else "r" for c in table.columns)
    head = " & ".join(LATEX_HEADERS.get(c, latex_escape(c)) for c in table.columns)
    body = []
    for row in _rows(table):
        if row[0] == "overall":
            body.append(r"\midrule")
        body.append(" & ".join(latex_escape(v) for v in row) + r" \\")
    lines = [rf"\begin{{tabular}}{{{spec}}}", r"\toprule", head + r" \\", r"\midrule", *body,
             r"\bottomrule", r"\end{tabular}"]
    return "\n".join(lines) + "\n"
