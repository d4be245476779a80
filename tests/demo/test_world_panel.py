from cocotasks.demo.world_panel import WorldPanel
from cocotasks.io.jsonio import load_json
from cocotasks.io.votes import read_votes


def test_world_panel_reproduces_the_worlds_own_votes(small_world):
    panel = WorldPanel.load(small_world)
    votes = read_votes(small_world / "votes_train.json")
    instances = load_json(small_world / "instances_train.json")
    objects = {}
    for ann in instances["annotations"]:
        if not ann["iscrowd"]:
            objects.setdefault(ann["image_id"], []).append(ann["id"])
    checked = 0
    for task, images in votes.items():
        for image_id, recorded in images.items():
            assert panel.votes(task, image_id, objects[image_id]) == recorded
            checked += 1
    assert checked > 20 and len(panel.names) == 5


def test_world_panel_votes_on_images_outside_the_worlds_lists(small_world):
    panel = WorldPanel.load(small_world)
    votes = read_votes(small_world / "votes_train.json")
    instances = load_json(small_world / "instances_train.json")
    listed = set(votes[1])
    other = next(img["id"] for img in instances["images"] if img["id"] not in listed)
    ann_ids = [a["id"] for a in instances["annotations"] if a["image_id"] == other and not a["iscrowd"]]
    first = panel.votes(1, other, ann_ids)
    assert first == panel.votes(1, other, ann_ids)
    assert set(first) == set(panel.names) and all(set(v) == set(ann_ids) for v in first.values())
