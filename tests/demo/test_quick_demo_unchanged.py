"""`cocotasks demo --quick --seed 0` gives the tables it gave before the house was rebuilt, number for number.

The fixture is a copy of those tables from the revision before the consolidation (issue 23). A change that
moves a figure on purpose updates the fixture in the same commit and says which rows moved and why.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from cocotasks.pipeline.demo import run_demo
from cocotasks.weights import weights_available

FIXTURE = Path(__file__).parent / "fixtures" / "quick_seed0"
TABLES = {
    "table1.csv": "stats", "agreement.csv": "stats", "annotator_agreement.csv": "stats", "dawid_skene.csv": "stats",
    "class_priors.csv": "stats", "table2.csv": "benchmark", "table3.csv": "benchmark",
    "per_task_gt.csv": "benchmark", "per_task_detections.csv": "benchmark", "context.csv": "context",
}


def quality_tables(report: Path) -> str:
    """The Markdown table rows of the report's quality-control section (per-annotator table and the trial)."""
    section = report.read_text().split("## Quality control")[1].split("\n## ")[0]
    return "\n".join(line for line in section.splitlines() if line.startswith("|")) + "\n"


@pytest.fixture(scope="module")
def quick_demo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if not weights_available():
        pytest.skip("MobileNetV2 weights not in torch's hub cache (run `cocotasks setup-weights`)")
    out = tmp_path_factory.mktemp("quick")
    run_demo(out, quick=True, seed=0, progress=False)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(TABLES))
def test_a_quick_demo_table_is_the_fixture(quick_demo: Path, name: str) -> None:
    assert (quick_demo / TABLES[name] / name).read_text() == (FIXTURE / name).read_text()


@pytest.mark.slow
def test_the_quick_demo_quality_tables_are_the_fixture(quick_demo: Path) -> None:
    assert quality_tables(quick_demo / "report" / "report.md") == (FIXTURE / "quality_tables.md").read_text()
