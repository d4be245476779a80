"""The rows of the paper's Tables 2 and 3: name, paper label and figures, and the estimator each one fits.

Every row builds an estimator of core's contract (:mod:`cocotasks.estimator`: ``fit(train) -> self``,
``predict_results(test)`` per-task COCO results). The learned rows are the presets of
``cocotasks.model``; this module adds the two rule-based rows and the paper's numbers.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Collection
from dataclasses import dataclass, field

from cocotasks.baselines.detector import TaskDetector
from cocotasks.baselines.pick_best_class import PickBestClass
from cocotasks.estimator import TaskEstimator
from cocotasks.io.errors import CocoTasksError
from cocotasks.model import DEFAULT_PROTOCOL, TABLE_ROWS, FinetuneConfig, GGNNEstimator, TrainConfig, preset

GT, DETECTIONS = "gt", "detections"
SETTING_LABELS = {GT: "ground-truth boxes", DETECTIONS: "detections"}
DETECTION_SET_PREFIX = "detections-"  # the setting of a named detection set: detections-{name}
# the paper's YOLOv2 column (SPEC §7: only these rows were reported); its Faster R-CNN column is ``Row.paper``
PAPER_YOLO = {"classifier": 0.291, "proposed-fusion": 0.332}


@dataclass(frozen=True)
class EstimatorOptions:
    """Settings shared by every row of a run: device, progress bars, the detector's settings,
    ``training`` overrides of the learned rows' ``cocotasks.model.TrainConfig`` (e.g.
    ``{"images_per_step": 8}``; applied on top of each preset), and ``finetune``: train the backbone of
    every learned row that reads φ end to end from the images, as the paper does (rows without visual
    input, or with the box instead, read no pixels and train as they are). ``protocol``: the learned rows'
    presets follow the paper's text (``"paper"``) or the authors' released code (``"authors"``), see
    ``cocotasks.model.presets`` and docs/protocols.md."""

    device: str = "cpu"
    progress: bool = False
    detector: dict[str, object] = field(default_factory=dict)
    training: dict[str, object] = field(default_factory=dict)
    finetune: FinetuneConfig | None = None
    protocol: str = DEFAULT_PROTOCOL


Factory = Callable[[int, EstimatorOptions], TaskEstimator]


def _detector(seed: int, options: EstimatorOptions) -> TaskEstimator:
    return TaskDetector(seed=seed, device=options.device, progress=options.progress, **options.detector)


def _pick_best_class(seed: int, options: EstimatorOptions) -> TaskEstimator:
    return PickBestClass()


def _learned(name: str, seed: int, options: EstimatorOptions) -> TaskEstimator:
    model, training = preset(name, options.protocol)
    overrides = dict(options.training)
    if "epochs" in overrides and "learning_rates" not in overrides:  # keep each row's schedule, stretched
        training = training.stretched(int(overrides.pop("epochs")))
    if overrides:
        training = TrainConfig.from_dict({**training.to_dict(), **overrides})
    finetune = options.finetune if model.visual_input == "phi" else None
    return GGNNEstimator(model=model, training=training, seed=seed, device=options.device, finetune=finetune,
                         progress=options.progress)


@dataclass(frozen=True)
class Row:
    """One table row.

    ``paper`` maps a setting to the paper's mAP@0.5 (Faster R-CNN detections); ``make(seed, options)``
    builds the row's estimator; ``reads`` maps each setting the row runs in to the test candidates it
    is given there: the ground-truth boxes (``gt``) or the detections (``detections``: every row gets
    the same candidates; pick best class and the paper's ranker keep those scoring at least 0.1
    themselves, as the paper prefilters; the authors' ranker ranks them all). The object detector reads
    the ground-truth split in the detections column, for it finds its own boxes in the images.
    ``needs_images``: the row learns from the pixels; ``single_seed``: trained once, as in the paper.
    ``fit_cost``: how long one fit and its predictions take, relative to the proposed model's (CPU seconds,
    mean of 3 seeds on the default demo, whose learned rows all train 20 epochs; the object detector, not in
    the demo, trains 14 Faster R-CNNs and is far the longest); the benchmark starts the longest fits first.
    """

    name: str
    label: str
    paper: dict[str, float]
    make: Factory
    reads: dict[str, str] = field(default_factory=lambda: {GT: GT, DETECTIONS: DETECTIONS})
    needs_images: bool = False
    single_seed: bool = False
    fit_cost: float = 0.0

    @property
    def settings(self) -> tuple[str, ...]:
        """The settings (table columns) the row runs in."""
        return tuple(self.reads)


def _row(name: str, gt: float | None, detections: float | None, **kwargs: object) -> Row:
    paper = {k: v for k, v in ((GT, gt), (DETECTIONS, detections)) if v is not None}
    label = kwargs.pop("label", None) or TABLE_ROWS[name]
    make = kwargs.pop("make", None) or functools.partial(_learned, name)
    return Row(name, label, paper, make, **kwargs)


ROWS: dict[str, Row] = {row.name: row for row in (
    _row("detector", None, 0.206, label="object detector", make=_detector, reads={DETECTIONS: GT},
         needs_images=True, single_seed=True, fit_cost=10.0),
    _row("pick-best-class", 0.386, 0.141, label="pick best class", make=_pick_best_class),
    _row("ranker", 0.564, 0.091, fit_cost=0.84),
    _row("classifier", 0.616, 0.288, fit_cost=0.66),
    _row("joint-classifier", 0.647, 0.302, fit_cost=0.21),
    _row("joint-classifier-class", 0.719, 0.301, fit_cost=0.32),
    _row("joint-ggnn-class", 0.763, 0.293, fit_cost=0.91),
    _row("weighted-aggregation", None, 0.303, reads={DETECTIONS: DETECTIONS}, fit_cost=0.98),
    _row("proposed", 0.771, 0.318, fit_cost=1.0),
    _row("proposed-fusion", 0.742, 0.326, fit_cost=1.0),
    _row("no-visual", 0.589, 0.237, fit_cost=0.81),
    _row("no-visual-box", 0.412, 0.152, fit_cost=0.78),
    _row("scene-transformer", None, None, fit_cost=0.91),
    _row("scene-transformer-fusion", None, None, fit_cost=0.91),
)}
TABLE2_ROWS = ("detector", "pick-best-class", "ranker", "classifier", "proposed-fusion", "scene-transformer-fusion")
TABLE3_ROWS = ("classifier", "joint-classifier", "joint-classifier-class", "joint-ggnn-class",
               "weighted-aggregation", "proposed", "proposed-fusion", "no-visual", "no-visual-box",
               "scene-transformer", "scene-transformer-fusion")
DEFAULT_ROWS = tuple(ROWS)


def detection_setting(name: str | None) -> str:
    """The setting (table column) of a detection set: ``detections`` unnamed, else ``detections-{name}``."""
    return DETECTIONS if name is None else f"{DETECTION_SET_PREFIX}{name}"


def setting_kind(setting: str) -> str:
    """``gt`` or ``detections``: the candidates a setting gives the rows."""
    return GT if setting == GT else DETECTIONS


def setting_label(setting: str) -> str:
    """A setting's column label, e.g. ``detections (yolo)`` for a named set."""
    return SETTING_LABELS.get(setting) or f"detections ({setting.removeprefix(DETECTION_SET_PREFIX)})"


def paper_figure(row: str, setting: str) -> float:
    """The paper's mAP@0.5 of ``row`` in ``setting`` (NaN when not reported): an unnamed or ``faster`` set
    is the paper's Faster R-CNN column, a ``yolo`` set its YOLOv2 column."""
    if setting == detection_setting("yolo"):
        return PAPER_YOLO.get(row, float("nan"))
    kind = DETECTIONS if setting == detection_setting("faster") else setting
    return ROWS[row].paper.get(kind, float("nan"))


def ordered_settings(settings: Collection[str]) -> list[str]:
    """The settings present, ground-truth boxes first, then the detection sets in order of appearance."""
    present = list(dict.fromkeys(settings))
    return [s for s in present if s == GT] + [s for s in present if s != GT]


def parse_rows(text: str | None) -> list[str]:
    """Row names from ``"a,b"`` (None or empty: every row); an unknown name is a one-line error."""
    if not text:
        return list(DEFAULT_ROWS)
    names = list(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    unknown = [n for n in names if n not in ROWS]
    if unknown:
        raise CocoTasksError(f"--rows: unknown row(s) {', '.join(unknown)}; valid rows: {', '.join(ROWS)}")
    return names


def make_estimator(name: str, seed: int, options: EstimatorOptions | None = None) -> TaskEstimator:
    """A fresh, unfitted estimator of row ``name`` for ``seed``."""
    if name not in ROWS:
        raise CocoTasksError(f"unknown row {name!r}; valid rows: {', '.join(ROWS)}")
    return ROWS[name].make(seed, options or EstimatorOptions())


def rows_help() -> str:
    """The row names with their paper labels, one per line (a click ``\\b`` block for ``--help``)."""
    width = max(len(name) for name in ROWS)
    lines = [f"  {r.name:<{width}}  {r.label}" for r in ROWS.values()]
    return "\b\nRows (name, paper label):\n" + "\n".join(lines)
