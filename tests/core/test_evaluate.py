import orjson
import pytest

from cocotasks.cli import main
from cocotasks.evaluate import (
    ap50,
    coco_eval_stats,
    evaluate_predictions,
    evaluate_task,
    evaluation_frame,
    match_results,
)
from cocotasks.io.errors import CocoTasksError
from cocotasks.io.task_files import task_file_path, write_task_file

from .fixtures import image, obj, task_data


def result(image_id, bbox, score):
    return {"image_id": image_id, "category_id": 1, "bbox": bbox, "score": score}


def gt():
    return task_data([obj(1, 1, 62, 10, 10, 20, 1), obj(2, 1, 62, 50, 40, 20, 0)], [image(1)])


def test_reference_cocoeval_figures(shared_data):
    d = shared_data / "coco2014"
    stats = coco_eval_stats(orjson.loads((d / "instances_val2014_100.json").read_bytes()),
                            orjson.loads((d / "instances_val2014_fakebbox100_results.json").read_bytes()))
    assert stats[0] == pytest.approx(0.5045806987249628, abs=1e-10)
    assert stats[1] == pytest.approx(0.6969727247299577, abs=1e-10)


def test_perfect_ranking_scores_one():
    ranked = [result(1, [10, 10, 20, 20], 0.9), result(1, [50, 40, 20, 20], 0.1)]
    assert evaluate_task(gt(), ranked) == pytest.approx(1.0)


def test_confident_non_preferred_object_is_a_false_positive():
    # precision is 1/2 at the only recall level reached -> interpolated AP = 0.5
    ap = evaluate_task(gt(), [result(1, [50, 40, 20, 20], 0.9), result(1, [10, 10, 20, 20], 0.8)])
    assert ap == pytest.approx(0.5)


def test_no_preferred_means_no_ap_and_no_predictions_mean_zero():
    none = task_data([obj(2, 1, 62, 50, 40, 20, 0)], [image(1)])
    assert evaluate_task(none, [result(1, [50, 40, 20, 20], 0.9)]) is None
    assert evaluate_task(gt(), []) == 0.0


def write_dataset(tmp_path):
    ann, pred = tmp_path / "ann", tmp_path / "pred"
    write_task_file(task_file_path(ann, 1, "test"), gt())
    write_task_file(task_file_path(ann, 2, "test"), task_data([obj(2, 1, 62, 50, 40, 20, 0)], [image(1)]))
    write_task_file(task_file_path(ann, 3, "test"), gt())
    pred.mkdir()
    (pred / "task_1_test.json").write_bytes(orjson.dumps([result(1, [50, 40, 20, 20], 0.9),
                                                          result(1, [10, 10, 20, 20], 0.8)]))
    return ann, pred


def test_evaluate_predictions_table(tmp_path):
    ann, pred = write_dataset(tmp_path)
    rows = evaluate_predictions(ann, pred, "test")
    assert [(r.task, r.ap50) for r in rows] == [(1, 0.5), (2, None), (3, 0.0)]
    assert "no prediction file" in rows[2].note and "left out of the mean" in rows[1].note
    frame = evaluation_frame(rows)
    assert frame["ap50"].iloc[-1] == pytest.approx(0.25)


def test_predictions_for_unknown_images_are_an_error(tmp_path):
    ann, pred = write_dataset(tmp_path)
    (pred / "task_1_test.json").write_bytes(orjson.dumps([result(99, [0, 0, 1, 1], 0.5)]))
    with pytest.raises(CocoTasksError, match=r"task_1_test\.json: \[0\]\.image_id: image 99 is not in the ground"):
        evaluate_predictions(ann, pred, "test")


def test_evaluate_cli_writes_csv_and_json(tmp_path, capsys):
    ann, pred = write_dataset(tmp_path)
    out = tmp_path / "out"
    main(["evaluate", "--annotations", str(ann), "--predictions", str(pred), "--out", str(out)])
    captured = capsys.readouterr()
    assert "note: task 3: no prediction file: scored 0" in captured.err
    lines = (out / "evaluation.csv").read_text().splitlines()
    assert lines[0] == "task,name,ap50,mask_ap50,images,preferred"
    assert lines[1] == "1,step on something,0.5,,1,1"  # no masks in the predictions: empty mask cell
    assert lines[2] == "2,sit comfortably,,,1,0"
    assert lines[4].startswith("mean,mAP@0.5,0.25,")
    doc = orjson.loads((out / "evaluation.json").read_bytes())
    assert doc["mean_ap50"] == 0.25 and doc["tasks"][1]["ap50"] is None
    assert doc["mean_mask_ap50"] is None and doc["tasks"][0]["mask_ap50"] is None
    record = orjson.loads((out / "provenance.json").read_bytes())
    assert record["command"] == "evaluate" and record["settings"] == {"split": "test", "tasks": [1, 2, 3]}
    assert record["inputs"]["predictions"]["files"] == 1 and record["inputs"]["annotations"]["files"] == 3
    assert record["predictions_made_by"] is None  # a hand-written predictions folder records nothing


def mask_case():
    """Two preferred squares; result 1 has the first's box but a mask over its left 8 px only (mask IoU
    0.4), result 2 a box off every object but the second's exact mask."""
    data = task_data([obj(1, 1, 62, 10, 10, 20, 1), obj(2, 1, 62, 50, 40, 20, 1)], [image(1)])
    results = [{**result(1, [10, 10, 20, 20], 0.9), "segmentation": [[10, 10, 18, 10, 18, 30, 10, 30]]},
               {**result(1, [80, 80, 20, 20], 0.8), "segmentation": data["annotations"][1]["segmentation"]}]
    return data, results


def test_mask_ap_against_pycocotools():
    data, results = mask_case()
    # box: tp then fp, recall 1/2 at precision 1; mask: fp then tp, recall 1/2 at precision 1/2
    assert evaluate_task(data, results) == pytest.approx(51 / 101)
    assert evaluate_task(data, results, "segm") == pytest.approx(0.5 * 51 / 101)
    assert evaluate_task(data, results, "segm") == pytest.approx(coco_eval_stats(data, results, "segm", [1])[1])


def test_evaluate_reports_mask_ap_when_predictions_carry_masks(tmp_path, capsys):
    data, results = mask_case()
    write_task_file(task_file_path(tmp_path / "ann", 1, "test"), data)
    (tmp_path / "pred").mkdir()
    (tmp_path / "pred" / "task_1_test.json").write_bytes(orjson.dumps(results))
    main(["evaluate", "--annotations", str(tmp_path / "ann"), "--predictions", str(tmp_path / "pred"),
          "--out", str(tmp_path / "out")])
    lines = (tmp_path / "out" / "evaluation.csv").read_text().splitlines()
    assert [float(v) for v in lines[1].split(",")[2:4]] == pytest.approx([51 / 101, 0.5 * 51 / 101])
    assert orjson.loads((tmp_path / "out" / "evaluation.json").read_bytes())["mean_mask_ap50"] == pytest.approx(
        0.5 * 51 / 101)
    (tmp_path / "pred" / "task_1_test.json").write_bytes(orjson.dumps([results[0], result(1, [0, 0, 5, 5], 0.1)]))
    with pytest.raises(CocoTasksError, match=r"task_1_test\.json: \[1\]\.segmentation: missing"):
        evaluate_predictions(tmp_path / "ann", tmp_path / "pred", "test")


def matching_case():
    """Preferred A, B and not-preferred C in image 1; a preferred crowd region D in image 2."""
    data = task_data([obj(1, 1, 62, 0, 0, 10, 1), obj(2, 1, 62, 20, 0, 10, 1), obj(3, 1, 62, 40, 0, 10, 0),
                      obj(4, 2, 62, 0, 0, 50, 1, crowd=1)], [image(1), image(2)])
    results = [result(1, [0, 0, 10, 10], 0.9),    # on A: tp
               result(1, [1, 0, 10, 10], 0.8),    # on A again, A taken: fp
               result(1, [40, 0, 10, 10], 0.7),   # on C (not preferred): fp
               result(1, [22, 0, 10, 10], 0.6),   # on B, IoU 80/120: tp
               result(1, [25, 0, 10, 10], 0.5),   # near B, IoU 50/150: fp
               result(2, [0, 0, 20, 20], 0.95),   # inside the crowd region: ignored
               {"image_id": 1, "category_id": 0, "bbox": [0, 0, 10, 10], "score": 1.0}]
    return data, results


def test_matching_is_the_evaluators_greedy_iou_half_assignment():
    data, results = matching_case()
    matched = match_results(data, results)
    assert matched["outcome"].tolist() == ["tp", "fp", "fp", "tp", "fp", "ignored", "other category"]
    assert matched["ann_id"].tolist() == [1, -1, -1, 2, -1, 4, -1]
    # the AP of that ranking by hand: precision 1 up to recall 1/2, then 2/4; 101-point interpolation
    assert ap50(data, results) == pytest.approx((51 * 1.0 + 50 * 0.5) / 101)


def test_matching_leaves_an_images_results_beyond_100_unevaluated():
    data = task_data([obj(1, 1, 62, 0, 0, 10, 1)], [image(1)])
    results = [result(1, [50, 50, 10, 10], 0.5 + i / 1000) for i in range(101)] + [result(1, [0, 0, 10, 10], 0.1)]
    matched = match_results(data, results)
    assert (matched["outcome"] == "fp").sum() == 100
    assert matched["outcome"].iloc[0] == "unevaluated" and matched["outcome"].iloc[-1] == "unevaluated"


def test_a_missing_predictions_folder_is_an_error(tmp_path, capsys):
    ann, pred = write_dataset(tmp_path)
    with pytest.raises(SystemExit) as exit_:
        main(["evaluate", "--annotations", str(ann), "--predictions", str(tmp_path / "nope"),
              "--out", str(tmp_path / "out")])
    assert exit_.value.code == 2
    assert capsys.readouterr().err.strip() == f"error: {tmp_path / 'nope'}: no such predictions folder"
    assert not (tmp_path / "out").exists()


def test_a_split_without_prediction_files_is_an_error(tmp_path):
    ann, pred = write_dataset(tmp_path)
    write_task_file(task_file_path(ann, 1, "train"), gt())
    with pytest.raises(CocoTasksError, match=r"pred: no train prediction files \(task_\{t\}_train\.json\) for tasks "
                                             r"\[1\] \(it holds task_1_test\.json: another --split\?\)"):
        evaluate_predictions(ann, pred, "train")
