"""The GGNN as an estimator of core's contract (:mod:`cocotasks.estimator`): ``fit``, ``predict_results``.

``GGNNEstimator(model=GGNNConfig(...), training=TrainConfig(...), seed=0)`` covers the GGNN, its
ablations and the classifier and ranker baselines (see ``cocotasks.model.presets``). Learned state:
``modules_`` (one network, or one per task when ``model.joint`` is False), ``tasks_``,
``feature_dim_``, ``history_`` (mean training loss per epoch, per network), ``epochs_done_``.
``predict_scores`` returns ``(n_objects, len(data.tasks))`` scores for the tasks of ``data``:
probabilities, fused with the auxiliary head when ``model.fusion``; for ``loss = "pairwise"`` the
ranker's score c = 1 − (r − 1) / n: with ``model.rank_n = "image"`` (paper §5) the image's candidates
with detection score ≥ 0.1 are ranked (rank r, n of them), the others score 0; with ``"global"`` (the
authors' code) every candidate is ranked and n is the largest per-image count of the task's images.
Detection scores are not multiplied in here:
``predict_results`` multiplies the probabilities by them, and leaves the ranker's c as it is
(``scores_are_final``). With ``warm_start=True``, ``fit`` continues a fitted estimator (e.g. one
restored with :meth:`GGNNEstimator.load_state_dict`) for the epochs it has left.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

import numpy as np
import torch
from torch import nn

from cocotasks.estimator import CandidateScorer
from cocotasks.io.errors import CocoTasksError
from cocotasks.model.data import Batch, iter_batches
from cocotasks.model.ggnn import GGNNConfig
from cocotasks.model.networks import network
from cocotasks.model.ranker_pairs import Pairs, iter_pair_batches, pair_steps, preference_pairs, twice
from cocotasks.model.train import TrainConfig, make_optimizer, train_epoch
from cocotasks.split import PREFILTER_MIN_SCORE, SplitData

if TYPE_CHECKING:
    from cocotasks.model.finetune import FinetuneConfig

STATE_FORMAT = "cocotasks-ggnn/1"
PREDICT_IMAGES_PER_BATCH = 256


def graph_inputs(module: nn.Module, batch: Batch) -> tuple:
    """The network's arguments for a batch of cached features (or boxes, or nothing, per its config; the
    whole-image features last for the transformer's ``image_token``)."""
    visual = {"phi": batch.phi, "box": batch.boxes, "none": None}[module.config.visual_input]
    inputs = visual, batch.classes, batch.scores, batch.segments, batch.n_images, batch.boxes
    return (*inputs, batch.image_phi) if module.config.image_token else inputs


def forward_features(module: nn.Module, batch: Batch) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Run the network on a batch of cached features (or boxes, or nothing, per its config)."""
    return module(*graph_inputs(module, batch))


def rank_scores(values: np.ndarray, image_index: np.ndarray, keep: np.ndarray | None = None,
                n: np.ndarray | None = None) -> np.ndarray:
    """Per image and column: 1 − (r − 1) / n over the kept objects (rank r = 1 the highest value,
    n = kept objects in the image, or ``n[column]`` for every image); objects not kept score 0."""
    keep = np.ones(len(values), dtype=bool) if keep is None else np.asarray(keep, dtype=bool)
    out = np.zeros(values.shape, dtype=np.float32)
    rows = np.flatnonzero(keep)
    index = image_index[rows]
    counts = np.bincount(index, minlength=int(image_index.max(initial=-1)) + 1)
    for col in range(values.shape[1]):
        order = np.lexsort((-values[rows, col], index))
        first = (np.cumsum(counts) - counts)[index[order]]
        ranks = np.arange(len(order)) - first + 1
        out[rows[order], col] = 1.0 - (ranks - 1) / (counts[index[order]] if n is None else n[col])
    return out


def largest_image_counts(data: SplitData) -> np.ndarray:
    """Per task of ``data``, the most candidates any image of the task's list holds (the authors' n)."""
    counts = np.diff(data.offsets)
    listed = data.member[data.offsets[:-1]]
    return np.array([counts[listed[:, k]].max(initial=1) for k in range(len(data.tasks))], dtype=np.float64)


def swapped_boxes(data: SplitData) -> SplitData:
    """``data`` with the authors' box input: x and w divided by the image height, y and h by its width."""
    hw = data.image_sizes[data.image_index][:, ::-1]
    return dataclasses.replace(data, boxes=(data.boxes_xywh / np.concatenate([hw, hw], axis=1)).astype(np.float32))


class GGNNEstimator(CandidateScorer):
    """The GGNN (or an ablation, or the classifier / ranker baselines) as a scikit-learn-style estimator."""

    @property
    def scores_are_final(self) -> bool:
        """The ranker's c is the final confidence; probabilities are multiplied by the detection score."""
        return self.model.loss == "pairwise"

    def __init__(self, model: GGNNConfig | None = None, training: TrainConfig | None = None, seed: int = 0,
                 device: str = "cpu", finetune: FinetuneConfig | None = None, progress: bool = False,
                 warm_start: bool = False) -> None:
        self.model = model or GGNNConfig()
        self.training = training or TrainConfig()
        self.seed = seed
        self.device = device
        self.finetune = finetune
        self.progress = progress
        self.warm_start = warm_start

    # -- building -------------------------------------------------------------------------------
    def _build(self, tasks: tuple[int, ...], feature_dim: int | None) -> None:
        self.tasks_ = tuple(tasks)
        self.feature_dim_ = feature_dim
        torch.manual_seed(self.seed)
        groups = [self.tasks_] if self.model.joint else [(t,) for t in self.tasks_]
        self.modules_ = [self._new_module(len(g)).to(self.device) for g in groups]
        self.task_groups_ = groups
        self.optimizers_ = [make_optimizer(m, self.training) for m in self.modules_]
        self.history_: list[list[float]] = []
        self.epochs_done_ = 0

    def _new_module(self, n_outputs: int) -> nn.Module:
        if self.finetune is None:
            return network(self.model, n_outputs, self.feature_dim_)
        from cocotasks.model.finetune import EndToEnd

        return EndToEnd(self.finetune, self.model, n_outputs)

    def _forward(self) -> Callable:
        if self.finetune is None:
            return forward_features
        from cocotasks.model.finetune import forward_crops

        return forward_crops

    def _batches(self, data: SplitData, images_per_batch: int, train: bool, seed: int) -> Iterator[Batch]:
        cap = (self.training.max_objects_per_image or None) if train else None
        replace = self.training.cap_replacement
        if self.finetune is None:
            return iter_batches(data, images_per_batch, shuffle=train, seed=seed, max_objects_per_image=cap,
                                replace=replace)
        from cocotasks.model.finetune import iter_crop_batches

        return iter_crop_batches(data, self.finetune, images_per_batch, shuffle=train, seed=seed,
                                 max_objects_per_image=cap, replace=replace)

    def _pair_batches(self, data: SplitData, pairs: Pairs, seed: int) -> Iterator[Batch]:
        if self.finetune is None:
            return iter_pair_batches(data, pairs, self.training.pairs_per_step, seed)
        from cocotasks.model.finetune import iter_crop_pair_batches

        return iter_crop_pair_batches(data, pairs, self.finetune, self.training.pairs_per_step, seed)

    def _model_input(self, data: SplitData) -> SplitData:
        """``data`` checked, with the box input normalised as ``model.box_normalisation`` says, and without
        whole-image vectors unless the model has an image token (no batch gathers what it does not read)."""
        self._check_data(data)
        if not self.model.image_token and data.image_features is not None:
            data = dataclasses.replace(data, image_features=None, image_feature_rows=None)
        swapped = self.model.visual_input == "box" and self.model.box_normalisation == "swapped"
        return swapped_boxes(data) if swapped else data

    def _check_data(self, data: SplitData) -> None:
        if self.model.visual_input == "phi" and self.finetune is None and data.features is None:
            raise CocoTasksError("visual_input = 'phi' needs features: load the split with a feature file")
        if self.model.image_token and (self.finetune is not None or data.image_features is None):
            raise CocoTasksError("model.image_token needs cached whole-image features: load the split with a feature "
                                 "file made by this version's `cocotasks features` (not with fine-tuning)")
        if self.finetune is not None and data.image_paths is None:
            raise CocoTasksError("fine-tuning needs the images: load the split with an images directory")
        if self.model.loss == "pairwise" and self.training.clip == "per-image":
            raise CocoTasksError("training.clip = 'per-image' clips images; the ranker's steps are pairs "
                                 "(use clip = 'step')")

    # -- the contract ---------------------------------------------------------------------------
    def fit(self, train_data: SplitData, *,
            callback: Callable[[GGNNEstimator], None] | None = None) -> GGNNEstimator:
        """Train for ``training.epochs`` epochs (with ``warm_start`` and a fitted estimator: the epochs left).

        ``callback(self)`` runs after every epoch (the train command saves a checkpoint there).
        """
        train_data = self._model_input(train_data)
        if self.warm_start and hasattr(self, "modules_"):
            if self.tasks_ != train_data.tasks or self.feature_dim_ != train_data.feature_dim:
                raise CocoTasksError(f"cannot resume: the saved model has tasks {list(self.tasks_)} and "
                                     f"{self.feature_dim_}-d features, the data {list(train_data.tasks)} and "
                                     f"{train_data.feature_dim}-d")
        else:
            self._build(train_data.tasks, train_data.feature_dim)
        forward = self._forward()
        parts = [train_data.select_tasks(list(g)) for g in self.task_groups_]
        pairs = None
        if self.model.loss == "pairwise":
            pairs, forward = [preference_pairs(p) for p in parts], twice(forward)
        step = self.training.images_per_step
        for epoch in range(self.epochs_done_, self.training.epochs):
            losses = []
            for k, (module, optimizer, part) in enumerate(zip(self.modules_, self.optimizers_, parts, strict=True)):
                seed = self.seed * 1_000_003 + epoch * 1009 + k
                torch.manual_seed(seed)
                if pairs is None:
                    batches, total = self._batches(part, step, train=True, seed=seed), -(-part.n_images // step)
                else:
                    batches = self._pair_batches(part, pairs[k], seed)
                    total = pair_steps(pairs[k], self.training.pairs_per_step)
                losses.append(train_epoch(module, optimizer, batches, forward, self.model.loss, self.training,
                                          epoch, self.device, total=total, progress=self.progress,
                                          desc=f"tasks {self.task_groups_[k]}"))
            self.history_.append(losses)
            self.epochs_done_ = epoch + 1
            if callback is not None:
                callback(self)
        return self

    @torch.no_grad()
    def predict_scores(self, data: SplitData) -> np.ndarray:
        """Scores ``(n_objects, len(data.tasks))`` for the tasks of ``data`` (all learned by ``fit``)."""
        self.require_fitted("modules_", data.tasks)
        data = self._model_input(data)
        forward = self._forward()
        learned = np.zeros((data.n_objects, len(self.tasks_)), dtype=np.float32)
        column = 0
        for module, group in zip(self.modules_, self.task_groups_, strict=True):
            module.eval()
            for batch in self._batches(data, PREDICT_IMAGES_PER_BATCH, train=False, seed=0):
                rows = batch.rows.numpy()
                main, aux = forward(module, batch.to(self.device))
                if self.model.loss == "pairwise":
                    values = main
                elif self.model.fusion:
                    values = (torch.sigmoid(main) + torch.sigmoid(aux)) / 2
                else:
                    values = torch.sigmoid(main)
                learned[rows, column:column + len(group)] = values.cpu().numpy()
            column += len(group)
        learned = learned[:, [self.tasks_.index(t) for t in data.tasks]]
        if self.model.loss == "pairwise" and self.model.rank_n == "global":
            return rank_scores(learned, data.image_index, n=largest_image_counts(data))
        if self.model.loss == "pairwise":
            return rank_scores(learned, data.image_index, keep=data.scores >= PREFILTER_MIN_SCORE)
        return learned

    @torch.no_grad()
    def node_states(self, data: SplitData, task: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """h⁰ and hᵀ of every object of ``data``, two ``(n_objects, hidden)`` arrays (see :meth:`GGNN.node_states`).

        They come from the network that scores ``task``: the one joint network when ``model.joint``
        (``task`` may be None), else that task's own. Needs a model on cached features (not fine-tuned).
        """
        self.require_fitted("modules_")
        if self.finetune is not None:
            raise CocoTasksError("node states need a model on cached features; this one fine-tuned its backbone")
        groups = [k for k, g in enumerate(self.task_groups_) if task is None or task in g]
        if not groups or (task is None and len(groups) > 1):
            raise CocoTasksError(f"the model has no network for task {task}" if task is not None
                                 else "the model has one network per task: name the task")
        data = self._model_input(data)
        module = self.modules_[groups[0]]
        module.eval()
        h0 = np.zeros((data.n_objects, self.model.hidden), dtype=np.float32)
        hT = np.zeros_like(h0)
        for batch in self._batches(data, PREDICT_IMAGES_PER_BATCH, train=False, seed=0):
            rows = batch.rows.numpy()
            first, last = module.node_states(*graph_inputs(module, batch.to(self.device)))
            h0[rows], hT[rows] = first.cpu().numpy(), last.cpu().numpy()
        return h0, hT

    # -- state ----------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """Everything needed to predict or to resume training (a copy: plain types and tensors)."""
        return copy.deepcopy({
            "format": STATE_FORMAT, "model": self.model.to_dict(), "training": self.training.to_dict(),
            "seed": self.seed, "finetune": None if self.finetune is None else self.finetune.to_dict(),
            "tasks": list(self.tasks_), "feature_dim": self.feature_dim_, "epochs_done": self.epochs_done_,
            "history": self.history_, "modules": [m.state_dict() for m in self.modules_],
            "optimizers": [o.state_dict() for o in self.optimizers_],
        })

    def load_state_dict(self, state: dict) -> None:
        """Restore the learned state saved by :meth:`state_dict` (hyperparameters must match)."""
        if state.get("format") != STATE_FORMAT:
            raise CocoTasksError(f"not a {STATE_FORMAT} state (format {state.get('format')!r})")
        if GGNNConfig.from_dict(state["model"]) != self.model:
            raise CocoTasksError("the saved model settings differ from this estimator's")
        self._build(tuple(state["tasks"]), state["feature_dim"])
        for module, saved in zip(self.modules_, state["modules"], strict=True):
            module.load_state_dict(saved)
        for optimizer, saved in zip(self.optimizers_, state["optimizers"], strict=True):
            optimizer.load_state_dict(saved)
        self.history_ = [list(x) for x in state["history"]]
        self.epochs_done_ = int(state["epochs_done"])

    @classmethod
    def from_state_dict(cls, state: dict, device: str = "cpu", warm_start: bool = False) -> GGNNEstimator:
        """Rebuild a fitted estimator from :meth:`state_dict` output (``warm_start``: to train it on)."""
        finetune = None
        if state.get("finetune") is not None:
            from cocotasks.model.finetune import FinetuneConfig

            finetune = FinetuneConfig.from_dict(state["finetune"])
        estimator = cls(GGNNConfig.from_dict(state["model"]), TrainConfig.from_dict(state["training"]),
                        seed=int(state["seed"]), device=device, finetune=finetune, warm_start=warm_start)
        estimator.load_state_dict(state)
        return estimator
