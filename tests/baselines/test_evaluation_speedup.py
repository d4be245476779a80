"""The benchmark's AP@0.5 (only IoU 0.5 evaluated) equals the full COCOeval summary's ``stats[1]``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cocotasks.evaluate import PREFERRED, ap50, coco_eval_stats
from cocotasks.io.task_files import read_task_file


@pytest.mark.parametrize("task", [1, 4, 10])
def test_same_figure_as_the_full_summary(small_world: Path, task: int) -> None:
    gt = read_task_file(small_world / "annotations" / f"task_{task}_test.json")
    rng = np.random.default_rng(task)
    results = [{"image_id": a["image_id"], "category_id": PREFERRED, "score": float(rng.random()),
                "bbox": [float(v + rng.normal(0, 4)) for v in a["bbox"]]} for a in gt["annotations"]]
    results += [{"image_id": r["image_id"], "category_id": PREFERRED, "score": float(rng.random()) / 2,
                 "bbox": [r["bbox"][0] + 30, r["bbox"][1], 15.0, 15.0]} for r in results[::3]]
    full = coco_eval_stats(gt, results, "bbox", [PREFERRED])[1]
    assert ap50(gt, results) == pytest.approx(full, abs=1e-12)
    assert 0.0 < full < 1.0
