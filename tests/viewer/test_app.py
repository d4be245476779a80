"""The viewer's API: filters, item overlays, and serving only what is asked from inside --images."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from cocotasks.cli import main
from cocotasks.io.task_files import read_task_file, task_file_path, write_task_file
from cocotasks.viewer.app import create_app
from cocotasks.viewer.viewed_split import ViewedSplit

from .conftest import BOTTLE, COUCH


def client(dataset: dict[str, Path], **options):
    viewed = ViewedSplit(dataset["annotations"], dataset["images"], "test", dataset["predictions"], dataset["votes"],
                      **options)
    return create_app(viewed).test_client()


def items(http, **query) -> list[tuple[int, int]]:
    response = http.get("/api/items", query_string=query)
    assert response.status_code == 200
    return [(i["task"], i["image"]) for i in response.get_json()]


def test_filters_select_by_task_class_agreement_and_outcome(dataset):
    http = client(dataset)
    assert items(http) == [(1, 10), (1, 11), (1, 12), (2, 11), (2, 12)]
    assert items(http, task=2) == [(2, 11), (2, 12)]
    assert items(http, category=COUCH) == [(1, 11), (2, 11)]
    assert items(http, task=1, category=BOTTLE) == [(1, 11)]
    assert items(http, agreement="split") == [(1, 10)]
    assert items(http, agreement="unanimous") == [(1, 11), (1, 12)]   # task 2 has no votes
    assert items(http, task=1, outcome="right") == [(1, 10), (1, 12)]
    assert items(http, outcome="fp") == [(1, 11)]
    assert items(http, outcome="missed") == [(1, 11), (2, 12)]   # task 2 has no prediction on image 12
    assert items(http, task=2, outcome="wrong") == [(2, 12)]
    assert http.get("/api/items?outcome=bogus").status_code == 400
    assert http.get("/api/items?task=x").status_code == 400


def test_item_carries_outlines_choice_votes_and_matched_predictions(dataset):
    http = client(dataset)
    item = http.get("/api/item/1/11").get_json()
    assert item["image"] == {"id": 11, "width": 160, "height": 120, "file_name": "000000000011.jpg"}
    couch, bottle = item["objects"]
    assert couch["polygons"] == [[10.0, 10.0, 70.0, 10.0, 70.0, 70.0, 10.0, 70.0]]
    assert (couch["chosen"], couch["missed"], couch["votes"]) == (True, True, [5, 5])
    assert (bottle["chosen"], bottle["missed"], bottle["votes"]) == (False, False, [0, 5])
    assert [(p["score"], p["outcome"]) for p in item["predictions"]] == [(0.8, "fp")]
    assert http.get("/api/item/2/10").status_code == 404   # image 10 is not one of task 2's
    facets = http.get("/api/facets").get_json()
    assert [t["number"] for t in facets["tasks"]] == [1, 2] and facets["agreements"] == ["unanimous", "split"]


def test_serves_only_what_is_asked(dataset):
    http = client(dataset)
    image = http.get("/image/10")
    assert image.status_code == 200 and image.mimetype == "image/jpeg"
    assert http.get("/image/99").status_code == 404
    assert http.get("/shared/overlay.js").status_code == 200
    assert http.get("/shared/annotate.js").status_code == 404    # the annotation app's own script is not shared
    assert http.get("/static/viewer.js").status_code == 200
    assert http.get("/static/../app.py").status_code == 404
    assert http.get("/image/..%2F..%2Fetc%2Fpasswd").status_code == 404
    assert http.post("/api/items").status_code == 405
    page = http.get("/")
    assert page.status_code == 200 and "script-src 'self'" in page.headers["Content-Security-Policy"]


def test_refuses_image_files_outside_the_images_folder(dataset):
    root = dataset["root"]
    (root / "secret.jpg").write_bytes((dataset["images"] / "000000000010.jpg").read_bytes())
    # a task file naming a path that climbs out of --images, and a link inside --images pointing out
    path = task_file_path(dataset["annotations"], 2, "test")
    data = read_task_file(path)
    data["images"][0]["file_name"] = "../secret.jpg"
    write_task_file(path, data)
    os.remove(dataset["images"] / "000000000012.jpg")
    os.symlink(root / "secret.jpg", dataset["images"] / "000000000012.jpg")
    http = client(dataset)
    assert http.get("/image/11").status_code == 404
    assert http.get("/image/12").status_code == 404
    assert http.get("/image/10").status_code == 200


def test_view_refuses_another_host_without_the_explicit_option(dataset, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["view", "--annotations", str(dataset["annotations"]), "--images", str(dataset["images"]),
              "--host", "0.0.0.0"])
    assert exit_info.value.code == 2
    assert "--allow-remote" in capsys.readouterr().err


def test_the_viewer_and_the_annotation_app_share_one_web_layer(dataset, tmp_path):
    from cocotasks.annotate.app import create_app as create_annotation_app
    from cocotasks.annotate.campaign import Campaign
    from cocotasks.web import SECURITY_HEADERS

    Campaign.create(str(tmp_path / "campaign.db")).close()
    app = create_annotation_app({"DATABASE_URL": str(tmp_path / "campaign.db"), "SECRET_KEY": "k",
                                 "INSTANCE_PATH": str(tmp_path / "instance")})
    viewer, annotation = client(dataset), app.test_client()
    for page in (viewer.get("/"), annotation.get("/login")):
        assert [(name, page.headers[name]) for name, _ in SECURITY_HEADERS] == list(SECURITY_HEADERS)
    assert dict(SECURITY_HEADERS)["Content-Security-Policy"].endswith("script-src 'self'")
    shared = viewer.get("/shared/overlay.js")
    assert shared.status_code == 200 and shared.data == annotation.get("/shared/overlay.js").data
    assert annotation.get("/static/annotate.js").status_code == 200
    assert viewer.get("/static/annotate.js").status_code == 404
