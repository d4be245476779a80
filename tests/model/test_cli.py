"""End to end through the CLI on the demo world: features -> train -> predict -> evaluate."""

from __future__ import annotations

import contextlib
import io
import tomllib
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from pycocotools import mask as mask_utils
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

from cocotasks.cli import cli, main
from cocotasks.evaluate import coco_from_dict, evaluate_task
from cocotasks.io.atomic import write_json_atomic
from cocotasks.io.jsonio import load_json


def _run(args: list[str]) -> str:
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, f"{args}: {result.output}{result.exception!r}"
    return result.output


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("demo")
    _run(["demo-world", "--out", str(root / "world"), "--small", "--seed", "0", "--quiet"])
    _run(["features", "--annotations", str(root / "world" / "annotations"), "--images", str(root / "world" / "images"),
          "--out", str(root / "features.h5"), "--detections", str(root / "world" / "detections_test.json"),
          "--random-weights", "--crop-size", "32", "--workers", "0"])
    return root


def _config(demo: Path, preset: str = "proposed-fusion", epochs: int = 2) -> Path:
    path = demo / f"{preset}.toml"
    _run(["train", "--init-config", str(path), "--preset", preset])
    text = path.read_text().replace('annotations = "annotations"', 'annotations = "world/annotations"')
    text = text.replace("epochs = 3", f"epochs = {epochs}")
    default_rates = "learning_rates = [\n    0.01,\n    0.001,\n    0.0001,\n]"
    text = text.replace(default_rates, f"learning_rates = {[0.01, 0.001][:epochs]}")
    path.write_text(text)
    return path


def test_init_config_holds_the_paper_defaults(tmp_path: Path) -> None:
    _run(["train", "--init-config", str(tmp_path / "run.toml")])
    document = tomllib.loads((tmp_path / "run.toml").read_text())
    training = document["training"]
    assert training["learning_rates"] == [1e-2, 1e-3, 1e-4] and training["optimizer"] == "sgd"
    assert training["clip_norm"] == 15 and training["max_objects_per_image"] == 64
    assert (training["main_weight"], training["aux_weight"]) == (10, 1)
    assert document["model"]["steps"] == 3 and document["model"]["hidden"] == 128


def test_train_resume_predict_and_evaluate(demo: Path) -> None:
    config = _config(demo)
    out = demo / "run"
    log = _run(["train", "--config", str(config), "--out", str(out), "--threads", "1"])
    assert "epoch 1/2: loss" in log and "epoch 2/2: loss" in log
    (out / "checkpoint_epoch2.pt").unlink()
    log = _run(["train", "--config", str(config), "--out", str(out)])
    assert "resuming from" in log and "epoch 2/2" in log and "epoch 1/2" not in log
    assert len(load_json(out / "training_log.json")["epochs"]) == 2
    ann = demo / "world" / "annotations"
    for extra, name in (([], "gt"), (["--detections", str(demo / "world" / "detections_test.json")], "det")):
        _run(["predict", "--checkpoint", str(out / "checkpoint_epoch2.pt"), "--annotations", str(ann),
              "--features", str(demo / "features.h5"), "--out", str(demo / name), *extra])
    gt = load_json(ann / "task_1_test.json")
    on_gt = load_json(demo / "gt" / "task_1_test.json")
    assert {r["category_id"] for r in on_gt} == {1}
    # every object is a candidate, crowd regions too, as in the authors' evaluation
    assert len(on_gt) == len(gt["annotations"]) and any(a["iscrowd"] for a in gt["annotations"])
    # each result on a ground-truth box carries that object's mask as compressed RLE
    coco = coco_from_dict(gt)
    object_masks = sorted((a["bbox"], int(coco.annToMask(a).sum())) for a in gt["annotations"])
    assert all(isinstance(r["segmentation"]["counts"], str) for r in on_gt)
    assert sorted((r["bbox"], int(mask_utils.area(r["segmentation"]))) for r in on_gt) == object_masks
    on_det = load_json(demo / "det" / "task_1_test.json")
    detections = load_json(demo / "world" / "detections_test.json")
    images = {i["id"] for i in gt["images"]}
    kept = [d for d in detections if d["image_id"] in images and d["score"] > 0.02]
    assert len(on_det) == len(kept)
    assert all(r["score"] <= d["score"] + 1e-9 for r, d in zip(sorted(on_det, key=lambda r: r["bbox"]),
                                                                 sorted(kept, key=lambda d: d["bbox"]), strict=True))
    for t in range(1, 15):
        ap = evaluate_task(load_json(ann / f"task_{t}_test.json"), load_json(demo / "gt" / f"task_{t}_test.json"))
        assert ap is None or 0.0 <= ap <= 1.0
    # every other result's mask spoilt (one pixel in the image's corner): box AP stays, mask AP drops
    (demo / "spoilt").mkdir()
    for path in (demo / "gt").glob("task_*_test.json"):
        results = load_json(path)
        for r in results[::2]:
            corner = np.zeros(r["segmentation"]["size"], dtype=np.uint8, order="F")
            corner[0, 0] = 1
            r["segmentation"] = {"size": list(corner.shape), "counts": mask_utils.encode(corner)["counts"].decode()}
        write_json_atomic(demo / "spoilt" / path.name, results)
    figures = {}
    for name in ("gt", "spoilt"):
        _run(["evaluate", "--annotations", str(ann), "--predictions", str(demo / name), "--split", "test",
              "--out", str(demo / f"evaluation_{name}")])
        figures[name] = {r["task"]: r for r in load_json(demo / f"evaluation_{name}" / "evaluation.json")["tasks"]}
        scored = [t for t, r in figures[name].items() if r["ap50"] is not None]
        assert scored and all((r["mask_ap50"] is None) == (r["ap50"] is None) for r in figures[name].values())
        for t in scored:  # each figure is pycocotools' own AP@0.5 of the same files, run directly
            for key, iou_type in (("ap50", "bbox"), ("mask_ap50", "segm")):
                expected = coco_eval_ap50(ann / f"task_{t}_test.json", demo / name / f"task_{t}_test.json", iou_type)
                assert figures[name][t][key] == pytest.approx(expected, abs=1e-12)
    assert all(figures["spoilt"][t]["ap50"] == figures["gt"][t]["ap50"] for t in scored)
    drops = [figures["gt"][t]["mask_ap50"] - figures["spoilt"][t]["mask_ap50"] for t in scored]
    assert min(drops) >= 0 and max(drops) > 0.2


def coco_eval_ap50(gt_path: Path, results_path: Path, iou_type: str) -> float:
    """``stats[1]`` of a plain COCOeval of the preferred category (1), reading both files itself."""
    with contextlib.redirect_stdout(io.StringIO()):
        gt = COCO(str(gt_path))
        evaluator = COCOeval(gt, gt.loadRes(str(results_path)), iou_type)
        evaluator.params.catIds = [1]
        evaluator.evaluate()
        evaluator.accumulate()
        evaluator.summarize()
    return float(evaluator.stats[1])


def test_changed_settings_in_a_run_directory_are_refused(demo: Path, capsys: pytest.CaptureFixture) -> None:
    config = _config(demo, "joint-classifier", epochs=1)
    _run(["train", "--config", str(config), "--out", str(demo / "run_b")])
    config.write_text(config.read_text().replace("seed = 0", "seed = 5"))
    with pytest.raises(SystemExit) as stop:
        main(["train", "--config", str(config), "--out", str(demo / "run_b")])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "other settings (seed 0 -> 5)" in err and err.count("\n") == 1


def test_train_and_predict_narrowed_by_tasks_and_split(demo: Path, capsys: pytest.CaptureFixture) -> None:
    config = _config(demo, "joint-classifier", epochs=1)
    out = demo / "run_test_split"
    log = _run(["train", "--config", str(config), "--out", str(out), "--tasks", "1,2", "--split", "test"])
    test_images = {i["id"] for t in (1, 2) for i in load_json(demo / "world" / "annotations" / f"task_{t}_test.json")
                   ["images"]}
    assert f"trained 2 task(s) on {len(test_images)} images" in log
    record = load_json(out / "provenance.json")
    assert record["command"] == "train" and record["settings"]["split"] == "test"
    assert record["settings"]["data"]["tasks"] == [1, 2] and record["inputs"]["annotations"]["files"] > 0
    _run(["predict", "--checkpoint", str(out / "checkpoint_epoch1.pt"), "--annotations",
          str(demo / "world" / "annotations"), "--features", str(demo / "features.h5"), "--tasks", "2",
          "--out", str(demo / "pred_task2")])
    assert sorted(p.name for p in (demo / "pred_task2").glob("task_*.json")) == ["task_2_test.json"]
    record = load_json(demo / "pred_task2" / "provenance.json")
    assert record["settings"] == {"split": "test", "tasks": [2], "candidates": "gt"}
    assert record["inputs"]["checkpoint"]["size"] == (out / "checkpoint_epoch1.pt").stat().st_size
    with pytest.raises(SystemExit):
        main(["predict", "--checkpoint", str(out / "checkpoint_epoch1.pt"), "--annotations",
              str(demo / "world" / "annotations"), "--features", str(demo / "features.h5"), "--tasks", "2,3",
              "--out", str(demo / "pred_task3")])
    assert "was not trained on tasks [3] (it has [1, 2])" in capsys.readouterr().err


@pytest.mark.parametrize("edit, message", [
    (("steps = 3", "steps = 3\ndepth = 2"), "unknown setting"),
    (('optimizer = "sgd"', 'optimizer = "lbfgs"'), "training.optimizer"),
    (('features = "features.h5"', 'features = "nowhere.h5"'), "feature file not found"),
])
def test_bad_run_files_give_one_line(demo: Path, tmp_path: Path, capsys: pytest.CaptureFixture,
                                     edit: tuple[str, str], message: str) -> None:
    config = _config(demo)
    bad = demo / "bad.toml"
    bad.write_text(config.read_text().replace(*edit))
    with pytest.raises(SystemExit) as stop:
        main(["train", "--config", str(bad), "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and message in err and err.count("\n") == 1
    assert not list((tmp_path).glob("run/*.pt"))


def test_predict_refuses_features_of_another_backbone(demo: Path, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture) -> None:
    config = _config(demo, "joint-classifier", epochs=1)
    _run(["train", "--config", str(config), "--out", str(tmp_path / "run")])
    world = demo / "world"
    _run(["features", "--annotations", str(world / "annotations"), "--images", str(world / "images"),
          "--out", str(tmp_path / "other.h5"), "--random-weights", "--crop-size", "40", "--workers", "0"])
    with pytest.raises(SystemExit):
        main(["predict", "--checkpoint", str(tmp_path / "run" / "checkpoint_epoch1.pt"), "--annotations",
              str(world / "annotations"), "--features", str(tmp_path / "other.h5"), "--out", str(tmp_path / "p")])
    err = capsys.readouterr().err
    assert "crop 40px" in err and "expects" in err and not (tmp_path / "p").exists()


def test_predict_reads_each_input_file_once(demo: Path, tmp_path: Path, request: pytest.FixtureRequest) -> None:
    _run(["train", "--config", str(_config(demo, preset="classifier", epochs=1)), "--out", str(tmp_path / "run"),
          "--threads", "1"])
    reads = request.getfixturevalue("json_reads")  # counting starts after training
    ann, detections = demo / "world" / "annotations", demo / "world" / "detections_test.json"
    for extra in ([], ["--detections", str(detections)]):
        reads.clear()
        _run(["predict", "--checkpoint", str(tmp_path / "run" / "checkpoint_epoch1.pt"), "--annotations", str(ann),
              "--features", str(demo / "features.h5"), "--out", str(tmp_path / "out"), *extra])
        assert reads == Counter([*sorted(ann.glob("task_*_test.json")), *([detections] if extra else [])])


def test_the_scene_transformer_from_the_cli_context_predict_and_show(demo: Path) -> None:
    config = _config(demo, "scene-transformer")
    document = tomllib.loads(config.read_text())
    assert document["model"]["context"] == "transformer" and document["model"]["box_input"]
    assert document["model"]["image_token"]
    out, ann = demo / "run_st", demo / "world" / "annotations"
    _run(["train", "--config", str(config), "--out", str(out)])
    checkpoint = str(out / "checkpoint_epoch2.pt")
    log = _run(["context", "--checkpoint", checkpoint, "--annotations", str(ann), "--features",
                str(demo / "features.h5"), "--out", str(demo / "ctx_st")])
    table = (demo / "ctx_st" / "context.csv").read_text().splitlines()
    assert table[0] == "task,accuracy_h0,accuracy_hT" and len(table) == 15 and "by hT" in log
    # the first layer's input and the last layer's output differ: the tokens took in their image
    assert any(row.split(",")[1] != row.split(",")[2] for row in table[1:])
    _run(["predict", "--checkpoint", checkpoint, "--annotations", str(ann), "--features", str(demo / "features.h5"),
          "--out", str(demo / "pred_st")])
    _run(["show", "--annotations", str(ann), "--images", str(demo / "world" / "images"), "--predictions",
          str(demo / "pred_st"), "--task", "1", "--out", str(demo / "show_st")])
    assert (demo / "show_st" / "gallery_task_1.png").stat().st_size > 0


def test_context_says_why_a_task_has_no_accuracy(demo: Path, tmp_path: Path) -> None:
    config = _config(demo, "proposed", epochs=1)
    _run(["train", "--config", str(config), "--out", str(tmp_path / "run"), "--tasks", "1,2"])
    ann = tmp_path / "ann"
    ann.mkdir()
    for task in (1, 2):
        data = load_json(demo / "world" / "annotations" / f"task_{task}_test.json")
        if task == 2:  # one test image: no object has neighbours in another image
            first = data["images"][0]["id"]
            data = {**data, "images": data["images"][:1],
                    "annotations": [a for a in data["annotations"] if a["image_id"] == first]}
        write_json_atomic(ann / f"task_{task}_test.json", data)
    log = _run(["context", "--checkpoint", str(tmp_path / "run" / "checkpoint_epoch1.pt"), "--annotations", str(ann),
                "--features", str(demo / "features.h5"), "--out", str(tmp_path / "ctx"), "--quiet"])
    lines = log.splitlines()
    assert lines[0].startswith("task  1: accuracy by h0 ")
    assert lines[1] == ("task  2: no accuracy: its objects lie in fewer than 2 images, or are no more than "
                        "--neighbours 5, so no object has 5 neighbours in other images")
