"""The one LaTeX table writer (Table 1, Tables 2/3, per-task tables) and its escaping."""

from __future__ import annotations

from cocotasks.text_tables import latex_table


def test_latex_table_escapes_aligns_and_rules() -> None:
    text = latex_table(["Task", "Fleiss' κ", "AP_50"], [["1", "0.5 ± 0.1", "a&b"], ["overall", "0.4", "50%"]],
                       left=1, rule_before={1})
    assert text == ("\\begin{tabular}{lrr}\n\\toprule\nTask & Fleiss' $\\kappa$ & AP\\_50 \\\\\n\\midrule\n"
                    "1 & 0.5 $\\pm$ 0.1 & a\\&b \\\\\n\\midrule\noverall & 0.4 & 50\\% \\\\\n"
                    "\\bottomrule\n\\end{tabular}\n")
