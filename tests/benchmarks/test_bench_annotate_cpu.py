"""The in-process CPU benchmark of the annotation app finishes its campaign: every item gets its K votes."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_annotate_cpu.py"


def test_the_campaign_ends_with_five_submits_per_item_and_prints_both_endpoints():
    out = subprocess.run([sys.executable, str(BENCH), "--images", "3", "--tasks", "2", "--annotators", "6"],
                         check=True, capture_output=True, text=True).stdout
    jobs = int(re.search(r"sqlite: (\d+) jobs on \d+ items \(K 5\), CPU per request", out)[1])
    assert jobs == 3 * 2 * 5  # images × tasks × K: the sixth annotator finds nothing left
    means = {name: float(re.search(rf"/api/{name} +mean ([0-9.]+) ms", out)[1]) for name in ("next", "submit")}
    both = float(re.search(r"both +mean ([0-9.]+) ms over (\d+) requests", out)[1])
    requests = int(re.search(r"over (\d+) requests", out)[1])
    assert requests == jobs + (jobs + 6)  # every submit, and a next for each job plus each annotator's last "none left"
    assert min(means.values()) <= both <= max(means.values())


def test_the_stop_rule_comparison_runs_both_campaigns_and_prints_the_ratio():
    out = subprocess.run([sys.executable, str(BENCH), "--images", "3", "--tasks", "2", "--annotators", "8",
                          "--annotators-per-item", "2", "--max-annotators-per-item", "4", "--stop-confidence", "0.99",
                          "--rounds", "1"], check=True, capture_output=True, text=True).stdout
    fixed = int(re.search(r"(\d+) jobs on 6 items \(K 2\)", out)[1])
    ruled = int(re.search(r"(\d+) jobs on 6 items \(stop when confident at 0.99, K 2 to M 4\)", out)[1])
    assert fixed == 6 * 2 and 6 * 2 <= ruled <= 6 * 4
    ratio = float(re.search(r"/api/submit CPU with the stop rule on / off: ([0-9.]+)", out)[1])
    assert ratio > 0


def test_one_request_a_job_finishes_the_campaign_with_one_next_per_annotator():
    out = subprocess.run([sys.executable, str(BENCH), "--images", "3", "--tasks", "2", "--annotators", "6",
                          "--one-request"], check=True, capture_output=True, text=True).stdout
    jobs = int(re.search(r"sqlite: (\d+) jobs on \d+ items \(K 5\), CPU per request", out)[1])
    requests = int(re.search(r"over (\d+) requests", out)[1])
    assert jobs == 3 * 2 * 5 and requests == jobs + 6  # every submit, and each annotator's first next only
    both = float(re.search(r"both +mean ([0-9.]+) ms over", out)[1])
    per_job = float(re.search(r"per job +([0-9.]+) ms \(one request a job", out)[1])
    assert per_job == pytest.approx(both * requests / jobs, rel=0.01)
