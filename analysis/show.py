"""Figures of single images and per-task galleries (``cocotasks show``), like the paper's Fig. 3."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from tqdm import tqdm

from cocotasks.figure_files import figure_bytes
from cocotasks.io.atomic import write_bytes_atomic
from cocotasks.io.errors import input_error
from cocotasks.io.task_files import find_task_files
from cocotasks.split import resolve_image_paths
from cocotasks.task_view import TaskView, gallery_rows, load_task_view
from cocotasks.vote_table import read_vote_table

from .drawing import CHOSEN, DISPLAY_SIZE, FALSE_POSITIVE, MISSED, display_scale, draw_choice, draw_predictions

PANEL_INCHES = 6.4
CELL_INCHES = 3.2
GALLERY_DPI = 150
CELL_PIXELS = round(CELL_INCHES * GALLERY_DPI)  # gallery images are drawn at their size on the page


def read_rgb(path: Path) -> np.ndarray:
    """An image file as an RGB uint8 array."""
    pixels = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if pixels is None:
        raise input_error(path, None, "not a readable image")
    return cv2.cvtColor(pixels, cv2.COLOR_BGR2RGB)


def _image_pixels(view: TaskView, image_id: int, path: Path) -> np.ndarray:
    pixels = read_rgb(path)
    record = view.image(image_id)
    if pixels.shape[:2] != (record["height"], record["width"]):
        raise input_error(path, None, f"image is {pixels.shape[1]}×{pixels.shape[0]} but the task file says "
                          f"{record['width']}×{record['height']}")
    return pixels


def choice_panel(view: TaskView, image_id: int, pixels: np.ndarray, size: int = DISPLAY_SIZE) -> np.ndarray:
    """The annotators' side: majority's choice in green, others faint, vote counts when read (long side ``size``)."""
    scale = display_scale(*pixels.shape[:2], size)
    return draw_choice(pixels, view.objects(image_id), view.vote_tags(image_id) if view.votes is not None else None,
                       scale)


def prediction_panel(view: TaskView, image_id: int, pixels: np.ndarray, size: int = DISPLAY_SIZE) -> np.ndarray:
    """The model's side: shown predictions with scores, true/false positives and missed objects apart."""
    scale = display_scale(*pixels.shape[:2], size)
    return draw_predictions(pixels, view.objects(image_id), view.shown(image_id), view.missed(image_id), scale)


def _legend(fig: Figure, view: TaskView) -> None:
    chosen = "chosen by the majority" + (" / true positive" if view.predictions is not None else "")
    handles = [Patch(color=np.array(CHOSEN) / 255, label=chosen)]
    if view.predictions is not None:
        handles += [Patch(color=np.array(FALSE_POSITIVE) / 255, label="false positive"),
                    Patch(color=np.array(MISSED) / 255, label="missed preferred object")]
    note = f"{view.shown_rule}, matched at IoU 0.5 as in the evaluator" \
        if view.predictions is not None else None
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=9, frameon=False,
               title=note, title_fontsize=8)


def _outcome_text(view: TaskView, image_id: int) -> str:
    row = view.summary(image_id)
    return f"{int(row.tp)} TP, {int(row.fp)} FP, {int(row.missed)} missed"


def image_figure(view: TaskView, image_id: int, pixels: np.ndarray) -> Figure:
    """One image: the majority's choice, and beside it the model's predictions when read."""
    panels = [(choice_panel(view, image_id, pixels), "chosen by annotators"
               + (" (votes yes/all)" if view.votes is not None else ""))]
    if view.predictions is not None:
        panels.append((prediction_panel(view, image_id, pixels), f"model: {_outcome_text(view, image_id)}"))
    height, width = panels[0][0].shape[:2]
    fig = Figure(figsize=(PANEL_INCHES * len(panels), PANEL_INCHES * height / width + 1.0), layout="constrained")
    for ax, (canvas, title) in zip(fig.subplots(1, len(panels), squeeze=False)[0], panels, strict=True):
        ax.imshow(canvas, interpolation="nearest")
        ax.set_title(title, fontsize=11)
        ax.set_axis_off()
    fig.suptitle(f"Task {view.task}: {view.name} — image {image_id}", fontsize=12)
    _legend(fig, view)
    return fig


def _cell_title(view: TaskView, row_name: str, image_id: int) -> str:
    summary = view.summary(image_id)
    if row_name.startswith("model"):
        return f"{image_id}: {_outcome_text(view, image_id)}"
    if row_name.startswith("annotators"):
        return f"{image_id}: disagreement {summary.split:.2f}"
    return f"{image_id}: {int(summary.intra_class)} within-class"


def gallery_figure(view: TaskView, rows: dict[str, list[int]], pixels: dict[int, np.ndarray]) -> Figure:
    """One row per gallery (model's best, worst, annotators split), ``len(row)`` images each."""
    columns = max(1, max(len(ids) for ids in rows.values()))
    fig = Figure(figsize=(CELL_INCHES * columns, (CELL_INCHES * 0.85 + 0.5) * len(rows) + 0.8), layout="constrained")
    subfigures = fig.subfigures(len(rows), 1, squeeze=False)[:, 0]
    for sub, (row_name, ids) in zip(subfigures, rows.items(), strict=True):
        sub.suptitle(row_name, fontsize=11, fontweight="bold")
        axes = sub.subplots(1, columns, squeeze=False)[0]
        for ax in axes:
            ax.set_axis_off()
        for ax, image_id in zip(axes, ids, strict=False):
            draw = prediction_panel if row_name.startswith("model") else choice_panel
            ax.imshow(draw(view, image_id, pixels[image_id], CELL_PIXELS), interpolation="nearest")
            ax.set_title(_cell_title(view, row_name, image_id), fontsize=8)
        if not ids:
            axes[0].text(0.5, 0.5, "no images", ha="center", va="center", transform=axes[0].transAxes)
    fig.suptitle(f"Task {view.task}: {view.name} ({view.split}, {len(view.images)} images)", fontsize=12)
    _legend(fig, view)
    return fig


def _paths(view: TaskView, image_ids: Sequence[int], images_dir: str | Path) -> dict[int, Path]:
    names = [view.image(i)["file_name"] for i in image_ids]
    return dict(zip(image_ids, resolve_image_paths(images_dir, names), strict=True))


def show_task(view: TaskView, images_dir: str | Path, out: str | Path, ids: Sequence[int] | None = None,
              limit: int = 4) -> list[Path]:
    """Write ``task_{t}_image_{id}.png`` per id of ``ids`` (images of the task), or ``gallery_task_{t}.png``."""
    out = Path(out)
    if ids:
        paths = _paths(view, ids, images_dir)
        written = []
        for image_id in ids:
            target = out / f"task_{view.task}_image_{image_id}.png"
            pixels = _image_pixels(view, image_id, paths[image_id])
            write_bytes_atomic(target, figure_bytes(image_figure(view, image_id, pixels), dpi=100))
            written.append(target)
        return written
    rows = gallery_rows(view, limit)
    wanted = list(dict.fromkeys(i for row in rows.values() for i in row))
    paths = _paths(view, wanted, images_dir)
    pixels = {i: _image_pixels(view, i, paths[i]) for i in wanted}
    target = out / f"gallery_task_{view.task}.png"
    write_bytes_atomic(target, figure_bytes(gallery_figure(view, rows, pixels), dpi=GALLERY_DPI))
    return [target]


def run_show(annotations: str | Path, images_dir: str | Path, out: str | Path, tasks: Sequence[int] | None = None,
             split: str = "test", predictions: str | Path | None = None, votes: str | Path | None = None,
             ids: Sequence[int] | None = None, limit: int = 4, min_score: float | None = None,
             progress: bool = True) -> list[Path]:
    """Figures for each task of ``tasks`` (default: every task of ``split`` with images); the written paths."""
    found = [t for t, _ in find_task_files(annotations, split)]
    if not found:
        raise input_error(annotations, None, f"no task_*_{split}.json files")
    missing = [t for t in tasks or [] if t not in found]
    if missing:
        raise input_error(annotations, None, f"no {split} annotations for task {missing[0]}")
    vote_table = read_vote_table(votes) if votes is not None else None
    views = [load_task_view(annotations, t, split, predictions, vote_table, min_score, votes or "votes")
             for t in tqdm(tasks or found, desc="read", unit="task", disable=not progress, leave=False)]
    views = [v for v in views if not v.images.empty]
    if not views:
        raise input_error(annotations, None, f"the {split} task files asked for have no images")
    members = {v.task: set(v.images["image_id"].tolist()) for v in views}
    if ids:
        absent = [i for i in ids if not any(i in m for m in members.values())]
        if absent:
            raise input_error(annotations, None, f"image {absent[0]} is in none of the tasks' {split} images")
    written: list[Path] = []
    for view in tqdm(views, desc="show", unit="task", disable=not progress, leave=False):
        task_ids = [i for i in ids if i in members[view.task]] if ids else None
        if ids and not task_ids:
            continue
        written += show_task(view, images_dir, out, task_ids, limit)
    return written
