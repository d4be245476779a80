"""Biased per-task image sampling and reproducible train/test image lists (paper §3).

Python API of ``cocotasks sample``::

    from cocotasks.sampling import sample_image_lists, check_image_lists
    result = sample_image_lists("instances_train2014.json", "train", per_task=3600, seed=0, out="lists")
    table = check_image_lists("lists", "instances_train2014.json")
"""

from cocotasks.sampling.draw import SHORTFALL_RULE, StratumDraw, TaskSample, sample_task_images
from cocotasks.sampling.lists import (
    DEFAULT_PER_TASK,
    SamplingResult,
    check_image_lists,
    sample_image_lists,
    union_of_lists,
)
from cocotasks.sampling.pool import ImagePool, merge_pools, read_pool
from cocotasks.sampling.strata import DEFAULT_MIX, IMAGE_CLASSES, STRATA, classify_images

__all__ = [
    "DEFAULT_MIX",
    "DEFAULT_PER_TASK",
    "IMAGE_CLASSES",
    "SHORTFALL_RULE",
    "STRATA",
    "ImagePool",
    "SamplingResult",
    "StratumDraw",
    "TaskSample",
    "check_image_lists",
    "classify_images",
    "merge_pools",
    "read_pool",
    "sample_image_lists",
    "sample_task_images",
    "union_of_lists",
]
