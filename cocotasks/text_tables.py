"""Tables as text for reports: GitHub-flavoured Markdown and LaTeX (booktabs), with LaTeX escaping."""

from __future__ import annotations

from collections.abc import Collection, Sequence

LATEX_SPECIALS = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
                  "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
                  "±": r"$\pm$", "κ": r"$\kappa$", "α": r"$\alpha$"}


def markdown_table(head: Sequence[str], body: Sequence[Sequence[str]], left: int = 1) -> str:
    """A Markdown table of text cells: the first ``left`` columns left-aligned, the rest right-aligned."""
    align = [":--" if i < left else "--:" for i in range(len(head))]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(align) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return "\n".join(lines) + "\n"


def latex_escape(text: str) -> str:
    """Escape LaTeX's special characters (and write ±, κ, α in math mode)."""
    return "".join(LATEX_SPECIALS.get(ch, ch) for ch in text)


def latex_table(head: Sequence[str], body: Sequence[Sequence[str]], left: int = 1,
                rule_before: Collection[int] = ()) -> str:
    """A booktabs ``tabular`` of text cells (escaped here), ready to ``\\input``.

    The first ``left`` columns are left-aligned, the rest right-aligned; a mid rule goes before each
    body row whose index is in ``rule_before``.
    """
    lines = [rf"\begin{{tabular}}{{{'l' * left}{'r' * (len(head) - left)}}}", r"\toprule",
             " & ".join(latex_escape(h) for h in head) + r" \\", r"\midrule"]
    for i, row in enumerate(body):
        lines += [r"\midrule"] if i in rule_before else []
        lines.append(" & ".join(latex_escape(c) for c in row) + r" \\")
    return "\n".join(lines + [r"\bottomrule", r"\end{tabular}"]) + "\n"
