"""Figures of images: boxes at the right pixels, outcomes as the evaluator matches, the show command."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import orjson
import pytest

from cocotasks.analysis.drawing import CHOSEN, FALSE_POSITIVE, MISSED, box_corners, draw_choice, draw_predictions
from cocotasks.analysis.show import read_rgb
from cocotasks.cli import main
from cocotasks.io.task_files import build_task_data, task_file_path, write_task_file
from cocotasks.io.votes import write_votes
from cocotasks.task_view import gallery_rows, load_task_view
from cocotasks.vote_table import read_vote_table

GREY = (100, 100, 100)
WIDTH, HEIGHT = 640, 480


def rectangle(ann_id: int, x: float, y: float, w: float, h: float, cls: int = 62) -> dict:
    return {"id": ann_id, "image_id": 7, "category_id": cls, "iscrowd": 0, "area": w * h, "bbox": [x, y, w, h],
            "segmentation": [[x, y, x + w, y, x + w, y + h, x, y + h]]}


# A and B preferred chairs, C a chair not preferred, D a couch not preferred
OBJECTS = [rectangle(1, 100, 50, 200, 120), rectangle(2, 400, 300, 100, 80), rectangle(3, 40, 300, 60, 60),
           rectangle(4, 500, 40, 80, 60, cls=63)]
LABELS = {1: 1, 2: 1, 3: 0, 4: 0}


def task_objects() -> list[dict]:
    return build_task_data([], OBJECTS, LABELS)["annotations"]


def test_box_corners_cover_the_box_pixels():
    assert box_corners([100, 50, 200, 120]) == ((100, 50), (299, 169))
    assert box_corners([10.4, 20.6, 5, 5], scale=2.0) == ((21, 41), (30, 50))


def test_chosen_boxes_sit_on_their_pixels_and_others_stay_faint():
    image = np.full((HEIGHT, WIDTH, 3), GREY, np.uint8)
    drawn = draw_choice(image, task_objects())
    green = np.all(drawn == CHOSEN, axis=2)
    # A's outline: the box's outermost two pixel rows and columns, x 100..299, y 50..169
    for x, y in [(100, 50), (299, 50), (100, 169), (299, 169), (101, 100), (298, 100), (200, 51), (200, 168)]:
        assert green[y, x], (x, y)
    assert not green[49, 200] and not green[170, 200] and not green[100, 99] and not green[100, 300]
    assert tuple(drawn[49, 200]) == GREY and tuple(drawn[100, 300]) == GREY
    # inside: the mask tinted green, not opaque
    inside = drawn[110, 200].astype(int)
    assert inside[1] > GREY[1] and inside[0] < GREY[1] and not green[110, 200]
    # C (not chosen): a faint outline only, no green
    assert not green[300:360, 40:100].any()
    assert drawn[300:360, 40:100].max() > GREY[0] and tuple(drawn[330, 70]) == GREY


def test_predictions_are_coloured_by_outcome_and_missed_objects_marked():
    import pandas as pd

    image = np.full((HEIGHT, WIDTH, 3), GREY, np.uint8)
    shown = pd.DataFrame({"bbox": [[100, 50, 200, 120], [40, 300, 60, 60]], "score": [0.9, 0.8],
                          "outcome": ["tp", "fp"], "ann_id": [1, -1]})
    drawn = draw_predictions(image, task_objects(), shown, missed=[2], scale=0.5)
    # at half size A spans x 50..149, y 25..84; C x 20..49, y 150..179; B x 200..249, y 150..189
    assert drawn.shape == (HEIGHT // 2, WIDTH // 2, 3)
    assert tuple(drawn[25, 120]) == CHOSEN and tuple(drawn[60, 50]) == CHOSEN and tuple(drawn[84, 149]) == CHOSEN
    assert tuple(drawn[60, 48]) == GREY and tuple(drawn[86, 100]) == GREY
    assert tuple(drawn[170, 20]) == FALSE_POSITIVE and tuple(drawn[179, 49]) == FALSE_POSITIVE
    assert tuple(drawn[160, 249]) == MISSED and tuple(drawn[189, 220]) == MISSED


def write_case(root: Path) -> tuple[Path, Path]:
    """Image 7 (task 1, test) as a file, its task file and raw votes."""
    annotations = root / "annotations"
    image = {"id": 7, "width": WIDTH, "height": HEIGHT, "file_name": "000000000007.jpg"}
    write_task_file(task_file_path(annotations, 1, "test"), build_task_data([image], OBJECTS, LABELS))
    images = root / "images"
    images.mkdir()
    cv2.imwrite(str(images / "000000000007.jpg"), np.full((HEIGHT, WIDTH, 3), 90, np.uint8))
    votes = {1: {7: {a: {1: 1, 2: int(a != "e"), 3: int(a in "ab"), 4: 0} for a in "abcde"}}}
    write_votes(root / "votes_test.json", votes)
    return annotations, images


def write_predictions(directory: Path) -> Path:
    results = [{"image_id": 7, "category_id": 1, "bbox": b, "score": s} for b, s in [
        ([100, 50, 200, 120], 0.9),   # A: tp
        ([40, 300, 60, 60], 0.8),     # C: fp
        ([105, 50, 200, 120], 0.7),   # A again: fp
        ([400, 300, 100, 80], 0.3),   # B, below the shown score: B is missed
    ]]
    directory.mkdir()
    (directory / "task_1_test.json").write_bytes(orjson.dumps(results))
    return directory


def test_outcomes_of_shown_predictions_are_the_evaluators(tmp_path: Path):
    annotations, _ = write_case(tmp_path)
    predictions = write_predictions(tmp_path / "preds")
    votes = read_vote_table(tmp_path / "votes_test.json")
    view = load_task_view(annotations, 1, "test", predictions, votes, min_score=0.5)
    assert view.shown(7)["outcome"].tolist() == ["tp", "fp", "fp"]
    assert view.missed(7) == [2]
    row = view.images.iloc[0]
    assert (row.tp, row.fp, row.missed) == (1, 2, 1)
    assert row.f1 == pytest.approx(2 / (2 + 3))
    assert view.vote_tags(7) == {1: (5, 5), 2: (4, 5), 3: (2, 5), 4: (0, 5)} and view.vote_tags(8) == {}
    # disagreement: 1 − agreement of 4/5 (0.6) and of 2/5 (0.4) -> 0.4 + 0.6
    assert row.split == pytest.approx(1.0)
    assert row.intra_class == 3  # chairs A, B chosen, C not
    view = load_task_view(annotations, 1, "test", predictions)  # the top k = 2 (A and B were chosen)
    assert view.shown(7)["score"].tolist() == [0.9, 0.8] and view.missed(7) == [2]
    view = load_task_view(annotations, 1, "test", predictions, min_score=0.2)
    assert view.shown(7)["outcome"].tolist() == ["tp", "fp", "fp", "tp"] and view.missed(7) == []
    assert list(gallery_rows(view, 2)) == ["model gets most right", "model gets most wrong"]
    (tmp_path / "wrong").mkdir()  # C alone: the image has predictions but no true positive
    (tmp_path / "wrong" / "task_1_test.json").write_bytes(orjson.dumps([{"image_id": 7, "category_id": 1,
                                                                         "bbox": [40, 300, 60, 60], "score": 0.8}]))
    nothing_right = load_task_view(annotations, 1, "test", tmp_path / "wrong", min_score=0.5)
    assert nothing_right.images["tp"].max() == 0 and nothing_right.images["fp"].max() == 1
    rows = gallery_rows(nothing_right, 2)
    assert rows["model gets most right"] == [] and rows["model gets most wrong"] == [7]


def test_show_writes_single_figures_and_galleries(tmp_path: Path):
    annotations, images = write_case(tmp_path)
    predictions = write_predictions(tmp_path / "preds")
    out = tmp_path / "figs"
    main(["show", "--annotations", str(annotations), "--images", str(images), "--task", "1", "--out", str(out),
          "--predictions", str(predictions), "--votes", str(tmp_path / "votes_test.json"), "--ids", "7", "--quiet"])
    figure = read_rgb(out / "task_1_image_7.png")
    assert figure.shape[1] == 1280  # two 6.4-inch panels at 100 dpi
    assert np.all(figure == CHOSEN, axis=2).sum() > 500 and np.all(figure == FALSE_POSITIVE, axis=2).sum() > 100
    main(["show", "--annotations", str(annotations), "--images", str(images), "--out", str(out), "--quiet"])
    assert (out / "gallery_task_1.png").is_file()


def test_show_refuses_an_image_outside_the_tasks(tmp_path: Path, capsys):
    annotations, images = write_case(tmp_path)
    with pytest.raises(SystemExit):
        main(["show", "--annotations", str(annotations), "--images", str(images), "--out", str(tmp_path / "o"),
              "--ids", "8", "--quiet"])
    assert "image 8 is in none of the tasks' test images" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_show_on_real_coco128_with_the_released_test_positives(shared_data: Path, tmp_path: Path):
    main(["convert", "--positives", str(shared_data / "coco-tasks" / "test_preferred"), "--instances",
          str(shared_data / "coco128" / "annotations" / "instances_train2017.json"), "--out", str(tmp_path / "conv")])
    view = load_task_view(tmp_path / "conv", 1, "test")
    image_id = int(view.images.sort_values("preferred").iloc[-1]["image_id"])
    main(["show", "--annotations", str(tmp_path / "conv"), "--images", str(shared_data / "coco128" / "images"),
          "--task", "1", "--ids", str(image_id), "--out", str(tmp_path / "figs"), "--quiet"])
    figure = read_rgb(tmp_path / "figs" / f"task_1_image_{image_id}.png")
    assert np.all(figure == CHOSEN, axis=2).sum() > 200
