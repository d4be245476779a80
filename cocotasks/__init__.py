"""COCO-Tasks toolkit: task-driven object detection, from image sampling to the GGNN model.

This package is the core every room meets at; it imports no room. Its bottom layer is ``io``,
which imports nothing else of ``cocotasks``: each file format's one definition and check (task
files, image lists, instances, votes, detections, positives-only, the HDF5 ``feature_file``),
``errors``, ``atomic`` writes and ``file_hash``. Above it: the task ``catalogue``, COCO
``categories`` and ``supercategories``; ``convert``; the split contract — ``split``
(``SplitData``, ``load_split``, ``select_detections``), ``estimator`` (``fit(split) -> self``,
``predict_results(split)``),
``task_results`` (``task_{t}_{split}.json`` paths, reading scores into COCO results) and
``class_priors``; the ``vote_table`` (one row per vote) and what reads it (``aggregation``, ``quality``,
``stopping`` (stop when confident), ``qualification``);
``evaluate`` (AP@0.5); ``weights`` (the backbone registry keyed by torchvision weights enums);
``task_view`` (a task's split for `show` and the viewer); ``text_tables``, ``figure_files``, ``overlays``;
the ``cli``; and ``demo``, the generated demo world.

The rooms, as ``cocotasks.<room>``: ``sampling``, ``annotate``, ``analysis`` (imports neither model
nor baselines), ``model`` (GGNN, batching, training), ``baselines`` (uses core and the names
``cocotasks.model`` exports), and ``pipeline`` (the ``cocotasks demo`` run that drives them all).
"""

__version__ = "0.1.0"
