"""COCO-Tasks toolkit: task-driven object detection, from image sampling to the GGNN model."""

__version__ = "0.1.0"
