"""Hand-made COCO instances documents for the sampling tests."""

from __future__ import annotations

import json
import random
from pathlib import Path

from cocotasks.categories import coco_categories
from cocotasks.io.instances import decode_instances
from cocotasks.sampling.pool import ImagePool, pool_from_columns

# COCO class ids used below (supercategory in brackets).
CHAIR, COUCH, BED = 62, 63, 65  # furniture
BENCH = 15  # outdoor
CUP, BOTTLE = 47, 44  # kitchen
PERSON = 1  # person


def instances_doc(objects: dict[int, list[int | tuple[int, int]]]) -> dict:
    """A COCO instances document: ``{image_id: [category | (category, iscrowd), ...]}``."""
    images, annotations = [], []
    for image_id, cats in objects.items():
        images.append({"id": image_id, "width": 640, "height": 480, "file_name": f"{image_id:012d}.jpg"})
        for entry in cats:
            category, crowd = entry if isinstance(entry, tuple) else (entry, 0)
            if crowd:
                segmentation: object = {"counts": [10, 5, 20], "size": [480, 640]}
            else:
                segmentation = [[1.5, 2.25, 30.0, 2.0, 30.0, 40.75, 1.0, 40.0]]
            annotations.append({
                "segmentation": segmentation,
                "area": 1000.0,
                "iscrowd": crowd,
                "image_id": image_id,
                "bbox": [1.0, 2.0, 29.0, 38.75],
                "category_id": category,
                "id": len(annotations) + 1,
            })
    return {"images": images, "annotations": annotations, "categories": [dict(c) for c in coco_categories()]}


def write_doc(path: Path, doc: dict, shuffle_seed: int | None = None, indent: int | None = None) -> Path:
    """Write ``doc`` as JSON; with ``shuffle_seed`` images, annotations and keys come in another order."""
    if shuffle_seed is not None:
        rng = random.Random(shuffle_seed)
        doc = {key: list(value) if isinstance(value, list) else value for key, value in doc.items()}
        for key in ("images", "annotations"):
            rng.shuffle(doc[key])
            doc[key] = [dict(rng.sample(list(row.items()), len(row))) for row in doc[key]]
        doc = dict(rng.sample(list(doc.items()), len(doc)))
    path.write_text(json.dumps(doc, indent=indent))
    return path


def strata_world(several: int, one_several: int, single: int, none: int, start: int = 1) -> dict:
    """Images relative to task 1 (furniture): ``several`` with chair+couch, ``one_several`` with two
    beds, ``single`` with one chair (plus a person), ``none`` with only a person and a cup."""
    objects: dict[int, list] = {}
    image_id = start
    for count, cats in (
        (several, [CHAIR, COUCH, PERSON]),
        (one_several, [BED, BED]),
        (single, [CHAIR, PERSON, PERSON]),
        (none, [PERSON, CUP]),
    ):
        for _ in range(count):
            objects[image_id] = cats
            image_id += 1
    return instances_doc(objects)


def pool_of(doc: dict, name: str) -> ImagePool:
    """The sampling pool of an instances document held in memory, checked as a file would be."""
    return pool_from_columns(decode_instances(json.dumps(doc).encode(), name), name)
