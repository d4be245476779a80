"""Scene context learned by the GGNN (paper §5): do neighbours by hᵀ come from scenes like the query's?

For each task and each object of the task's images (the query), the ``k`` nearest other objects by
Euclidean distance between node states are retrieved, once by h⁰ and once by hᵀ; objects of the
query's own image are left out, since they share its scene by definition. The COCO classes present
in the query's image predict those present in each neighbour's image; the accuracy is the share of
the 80 classes predicted right (present in both or absent from both), averaged over all (query,
neighbour) pairs. h⁰ sees one object; hᵀ has received messages from the whole image.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import torch
from matplotlib.figure import Figure
from tqdm import tqdm

from cocotasks.catalogue import load_catalogue
from cocotasks.categories import coco_categories
from cocotasks.figure_files import write_figure
from cocotasks.io.atomic import write_text_atomic
from cocotasks.io.errors import CocoTasksError
from cocotasks.model.ggnn_estimator import GGNNEstimator
from cocotasks.split import SplitData

NEIGHBOURS = 5
CONTEXT_COLUMNS = ["task", "accuracy_h0", "accuracy_hT"]
QUERY_CHUNK = 2048


def scene_classes(data: SplitData) -> np.ndarray:
    """``(n_images, 80)`` bool: which COCO classes each image's candidates hold."""
    column = {c["id"]: k for k, c in enumerate(coco_categories())}
    present = np.zeros((data.n_images, len(column)), dtype=bool)
    known = np.isin(data.class_ids, list(column))
    present[data.image_index[known], [column[c] for c in data.class_ids[known]]] = True
    return present


def nearest_other_images(states: np.ndarray, image_index: np.ndarray, k: int) -> np.ndarray:
    """``(n, k)`` rows of the ``k`` states nearest each state (Euclidean), among other images' objects."""
    x = torch.from_numpy(np.ascontiguousarray(states, dtype=np.float32))
    images = torch.from_numpy(image_index)
    out = np.empty((len(x), k), dtype=np.int64)
    for start in range(0, len(x), QUERY_CHUNK):
        distances = torch.cdist(x[start:start + QUERY_CHUNK], x)
        distances[images[start:start + QUERY_CHUNK, None] == images[None, :]] = float("inf")
        out[start:start + QUERY_CHUNK] = torch.topk(distances, k, largest=False).indices.numpy()
    return out


def retrieval_accuracy(states: np.ndarray, image_index: np.ndarray, scenes: np.ndarray, k: int) -> float:
    """Mean share of classes whose presence in the query's scene matches a neighbour's (see the module)."""
    neighbours = nearest_other_images(states, image_index, k)
    query = scenes[image_index][:, None, :]
    retrieved = scenes[image_index[neighbours]]
    return float((query == retrieved).mean())


def scene_context(estimator: GGNNEstimator, data: SplitData, k: int = NEIGHBOURS,
                  progress: bool = False) -> pd.DataFrame:
    """Per task of ``data``: retrieval accuracy by h⁰ and by hᵀ (:data:`CONTEXT_COLUMNS`).

    A task whose images hold ``k`` or fewer objects, or one image only, gets NaN (nothing to retrieve).
    """
    if not estimator.model.propagates:
        raise CocoTasksError("the model has no propagation steps (steps = 0): h⁰ and hᵀ are the same")
    scenes = scene_classes(data)
    states: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    rows = []
    for task in tqdm(data.tasks, desc="context", unit="task", disable=not progress, leave=False):
        network = 0 if estimator.model.joint else task
        if network not in states:
            states[network] = estimator.node_states(data, None if estimator.model.joint else task)
        h0, hT = states[network]
        members = np.flatnonzero(data.member[:, data.task_column(task)])
        images = data.image_index[members]
        if len(np.unique(images)) < 2 or len(members) <= k:
            rows.append([task, np.nan, np.nan])  # too few objects in other images to retrieve k neighbours
            continue
        rows.append([task, retrieval_accuracy(h0[members], images, scenes, k),
                     retrieval_accuracy(hT[members], images, scenes, k)])
    return pd.DataFrame(rows, columns=CONTEXT_COLUMNS)


def context_figure(table: pd.DataFrame, names: dict[int, str]) -> Figure:
    """Bars per task: accuracy of the predicted scene classes, neighbours by h⁰ against hᵀ."""
    fig = Figure(figsize=(max(6.0, 0.7 * len(table) + 2.0), 4.2), layout="constrained")
    ax = fig.subplots()
    x = np.arange(len(table))
    ax.bar(x - 0.2, table["accuracy_h0"], width=0.4, label="neighbours by $h^0$", color="0.6")
    ax.bar(x + 0.2, table["accuracy_hT"], width=0.4, label="neighbours by $h^T$", color="tab:blue")
    values = table[["accuracy_h0", "accuracy_hT"]].to_numpy()
    low = float(np.nanmin(values)) if np.isfinite(values).any() else 0.0
    ax.set_ylim(max(0.0, low - (1.0 - low) * 0.5), 1.0)
    ax.set_xticks(x, [str(t) for t in table["task"]])
    ax.set_xlabel("task")
    ax.set_ylabel("accuracy of the predicted scene classes")
    ax.set_title("Scene context: classes of a neighbour's scene predicted from the query's")
    ax.legend(loc="upper left", ncols=2)
    ax.grid(axis="y", alpha=0.3)
    labels = [f"{t}: {names.get(int(t), '')}" for t in table["task"]]
    ax.text(1.01, 1.0, "\n".join(labels), transform=ax.transAxes, fontsize=7, va="top")
    return fig


def write_context(table: pd.DataFrame, out: str | Path) -> list[Path]:
    """Write ``context.csv`` and the bar chart ``context.png`` / ``context.pdf`` into ``out``."""
    catalogue = load_catalogue()
    names = {t: catalogue[t].name for t in table["task"] if t in catalogue.numbers}
    csv = Path(out) / "context.csv"
    write_text_atomic(csv, table.to_csv(index=False, float_format="%.6f"))
    return [csv, *write_figure(context_figure(table, names), Path(out) / "context", ("png", "pdf"))]
