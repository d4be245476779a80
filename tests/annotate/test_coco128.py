"""The real COCO128 images and masks (polygons and crowd RLE): import them and render their jobs."""

from __future__ import annotations

import json
import re

import cv2
import numpy as np
import pytest
from pycocotools import mask as mask_utils

from cocotasks.annotate.accounts import add_user
from cocotasks.annotate.app import create_app
from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.importer import import_campaign
from cocotasks.io.image_lists import read_image_list
from tests.annotate.conftest import CHROMIUM, CHROMIUM_ARGS, PASSWORD, Browser, serve_in_thread


@pytest.fixture(scope="module")
def coco128_campaign(shared_data, tmp_path_factory):
    """Task 1 over all 128 images, plus the real COCO-Tasks lists restricted to COCO128's images."""
    root = shared_data / "coco128"
    instances = root / "annotations" / "instances_train2017.json"
    ids = {img["id"] for img in json.loads(instances.read_text())["images"]}
    lists = tmp_path_factory.mktemp("coco128_lists")
    (lists / "imgIds_task_1_train.txt").write_text("".join(f"{i}\n" for i in sorted(ids)))
    real = shared_data / "coco-tasks" / "image_lists"
    for task in (3, 10):
        for split in ("train", "test"):
            kept = [i for i in read_image_list(real / f"imgIds_task_{task}_{split}.txt") if i in ids]
            (lists / f"imgIds_task_{task}_{split}.txt").write_text("".join(f"{i}\n" for i in kept))
    db = tmp_path_factory.mktemp("coco128_db") / "campaign.db"
    store = Campaign.create(str(db))
    added = import_campaign(store.engine, [instances], lists, root / "images" / "train2017", progress=False)
    add_user(store.engine, "root", "admin", PASSWORD)
    store.close()
    return db, added, json.loads(instances.read_text())


def test_import_of_the_real_images(coco128_campaign):
    _, added, data = coco128_campaign
    assert added["images"] == len(data["images"]) == 128
    assert added["objects"] == len(data["annotations"]) == 939
    assert added["items"] > 128  # task 1 over everything plus the real lists' hits


def test_a_job_renders_every_real_mask(coco128_campaign, tmp_path):
    db, _, data = coco128_campaign
    app = create_app({"DATABASE_URL": str(db), "SECRET_KEY": "k", "INSTANCE_PATH": str(tmp_path)})
    admin = Browser(app.test_client())
    assert admin.login("root").status_code == 302
    crowd_ann = next(a for a in data["annotations"] if a["iscrowd"])
    image = next(i for i in data["images"] if i["id"] == crowd_ann["image_id"])
    job = admin.client.get(f"/api/job/1/{image['id']}").get_json()["job"]
    expected = [a for a in data["annotations"] if a["image_id"] == image["id"]]
    assert [o["id"] for o in job["objects"]] == sorted(a["id"] for a in expected)
    drawn = {o["id"]: o for o in job["objects"]}
    for ann in expected:
        shown = drawn[ann["id"]]
        assert shown["crowd"] == bool(ann["iscrowd"])
        if isinstance(ann["segmentation"], list):
            assert len(shown["polygons"]) == len(ann["segmentation"])
    rle = mask_utils.frPyObjects(crowd_ann["segmentation"], image["height"], image["width"])
    canvas = np.zeros((image["height"], image["width"]), dtype=np.uint8)
    for flat in drawn[crowd_ann["id"]]["polygons"]:
        cv2.fillPoly(canvas, [np.round(np.array(flat).reshape(-1, 2)).astype(np.int32)], 1)
    truth = mask_utils.decode(rle)
    iou = np.logical_and(canvas, truth).sum() / np.logical_or(canvas, truth).sum()
    assert iou > 0.85  # the outline drawn for the crowd RLE covers the mask
    picture = admin.client.get(f"/image/{image['id']}")
    assert picture.status_code == 200 and len(picture.data) > 10_000
    assert admin.client.get("/").status_code == 200


@pytest.mark.browser
@pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian's chromium is not installed (apt-get install chromium)")
def test_real_masks_in_a_real_browser(coco128_campaign, tmp_path, artefacts):
    from playwright.sync_api import expect, sync_playwright

    db, _, data = coco128_campaign
    app = create_app({"DATABASE_URL": str(db), "SECRET_KEY": "k", "INSTANCE_PATH": str(tmp_path)})
    crowd_ann = next(a for a in data["annotations"] if a["iscrowd"])
    image_id = crowd_ann["image_id"]
    anns = [a for a in data["annotations"] if a["image_id"] == image_id]
    multi = next(
        (a for a in anns if not a["iscrowd"] and len(a["segmentation"]) > 1),
        next(a for a in anns if not a["iscrowd"]),
    )
    with serve_in_thread(app) as url, sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(url + "/login")
            page.fill("input[name=name]", "root")
            page.fill("input[name=password]", PASSWORD)
            page.click("button[type=submit]")
            page.goto(url + f"/review/1/{image_id}")
            page.wait_for_selector(".shapes g.object polygon")
            expect(page.locator(".shapes g.object")).to_have_count(sum(1 for a in anns if not a["iscrowd"]))
            expect(page.locator(".crowds g.crowd")).to_have_count(sum(1 for a in anns if a["iscrowd"]))
            target = page.locator(f'.shapes g[data-ann="{multi["id"]}"]')
            page.locator(f'#object-list li[data-ann="{multi["id"]}"]').click()  # badges may cover its centre
            expect(target).to_have_class(re.compile(r".*\bselected\b"))
            page.wait_for_function("() => document.querySelector('#canvas image').getBBox().width > 0")
            page.screenshot(path=str(artefacts / "coco128_job.png"))
            print(f"screenshot: {artefacts / 'coco128_job.png'}")
        finally:
            browser.close()
