"""The rows of the paper's Tables 2 and 3: name, paper label and figures, and the estimator each one fits.

Every row answers to the estimator contract of ``cocotasks.model`` (``fit(train) -> self``, then
``predict_proba(data)`` scores per candidate), except the object detector, which finds its own boxes
(``predict_results(data)``, per-task COCO results). The learned rows are the presets of
:mod:`cocotasks.model.presets`; this module adds the two rule-based rows and the paper's numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from cocotasks.baselines.detector import TaskDetector
from cocotasks.baselines.pick_best_class import MIN_DETECTION_SCORE, PickBestClass
from cocotasks.errors import CocoTasksError
from cocotasks.model import PRESETS, TABLE_ROWS, GGNNEstimator, TrainConfig, preset
from cocotasks.split import DETECTION_MIN_SCORE

GT, DETECTIONS = "gt", "detections"
SETTINGS = (GT, DETECTIONS)
SETTING_LABELS = {GT: "ground-truth boxes", DETECTIONS: "detections"}


@dataclass(frozen=True)
class Row:
    """One table row.

    ``paper`` maps a setting to the paper's mAP@0.5 (Faster R-CNN detections); ``settings`` are the
    columns it runs in; on detections its candidates are those scoring above ``min_detection_score``
    (the paper prefilters at 0.1 for pick best class and the ranker); ``own_boxes``: the row finds its
    own boxes (the detector); ``single_seed``: trained once, as in the paper.
    """

    name: str
    label: str
    paper: dict[str, float]
    settings: tuple[str, ...] = SETTINGS
    min_detection_score: float = DETECTION_MIN_SCORE
    own_boxes: bool = False
    single_seed: bool = False


def _row(name: str, gt: float | None, detections: float, **kwargs: object) -> Row:
    paper = {DETECTIONS: detections} if gt is None else {GT: gt, DETECTIONS: detections}
    label = kwargs.pop("label", None) or TABLE_ROWS[name]
    return Row(name, label, paper, **kwargs)


ROWS: dict[str, Row] = {row.name: row for row in (
    _row("detector", None, 0.206, label="object detector", settings=(DETECTIONS,), own_boxes=True,
         single_seed=True),
    _row("pick-best-class", 0.386, 0.141, label="pick best class", min_detection_score=MIN_DETECTION_SCORE),
    _row("ranker", 0.564, 0.091, min_detection_score=MIN_DETECTION_SCORE),
    _row("classifier", 0.616, 0.288),
    _row("joint-classifier", 0.647, 0.302),
    _row("joint-classifier-class", 0.719, 0.301),
    _row("joint-ggnn-class", 0.763, 0.293),
    _row("weighted-aggregation", None, 0.303, settings=(DETECTIONS,)),
    _row("proposed", 0.771, 0.318),
    _row("proposed-fusion", 0.742, 0.326),
    _row("no-visual", 0.589, 0.237),
    _row("no-visual-box", 0.412, 0.152),
)}
TABLE2_ROWS = ("detector", "pick-best-class", "ranker", "classifier", "proposed-fusion")
TABLE3_ROWS = ("classifier", "joint-classifier", "joint-classifier-class", "joint-ggnn-class",
               "weighted-aggregation", "proposed", "proposed-fusion", "no-visual", "no-visual-box")
DEFAULT_ROWS = tuple(ROWS)


@dataclass(frozen=True)
class EstimatorOptions:
    """Settings shared by every row of a run: device, progress bars, the detector's settings, and
    ``training`` overrides of the learned rows' :class:`~cocotasks.model.train.TrainConfig` (e.g.
    ``{"images_per_step": 8}``; applied on top of each preset)."""

    device: str = "cpu"
    progress: bool = False
    detector: dict[str, object] = field(default_factory=dict)
    training: dict[str, object] = field(default_factory=dict)


def parse_rows(text: str | None) -> list[str]:
    """Row names from ``"a,b"`` (None or empty: every row); an unknown name is a one-line error."""
    if not text:
        return list(DEFAULT_ROWS)
    names = list(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    unknown = [n for n in names if n not in ROWS]
    if unknown:
        raise CocoTasksError(f"--rows: unknown row(s) {', '.join(unknown)}; valid rows: {', '.join(ROWS)}")
    return names


def make_estimator(name: str, seed: int, options: EstimatorOptions | None = None) -> object:
    """A fresh, unfitted estimator of row ``name`` for ``seed``."""
    options = options or EstimatorOptions()
    if name == "detector":
        return TaskDetector(seed=seed, device=options.device, progress=options.progress, **options.detector)
    if name == "pick-best-class":
        return PickBestClass()
    if name not in PRESETS:
        raise CocoTasksError(f"unknown row {name!r}; valid rows: {', '.join(ROWS)}")
    model, training = preset(name)
    overrides = dict(options.training)
    if "epochs" in overrides and "learning_rates" not in overrides:  # keep each row's schedule, stretched
        training = training.stretched(int(overrides.pop("epochs")))
    if overrides:
        training = TrainConfig.from_dict({**training.to_dict(), **overrides})
    return GGNNEstimator(model=model, training=training, seed=seed, device=options.device,
                         progress=options.progress)


def rows_help() -> str:
    """The row names with their paper labels, one per line (a click ``\\b`` block for ``--help``)."""
    width = max(len(name) for name in ROWS)
    lines = [f"  {r.name:<{width}}  {r.label}" for r in ROWS.values()]
    return "\b\nRows (name, paper label):\n" + "\n".join(lines)
