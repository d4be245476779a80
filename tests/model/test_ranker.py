"""The ranker as the authors run it: pairs counted by hand, minibatches of 32 pairs, rank scores c = 1 − (r − 1)/n."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from cocotasks.model.ggnn_estimator import GGNNEstimator, rank_scores
from cocotasks.model.presets import preset
from cocotasks.model.ranker_pairs import (
    PairBatch,
    iter_pair_batches,
    make_pair_batch,
    pair_steps,
    pairwise_loss,
    preference_pairs,
    twice,
)
from cocotasks.model.train import TrainConfig
from cocotasks.split import SplitData, load_split
from cocotasks.task_results import task_results


def hand_split(images: list[list[tuple[int, float]]], member: list[bool] | None = None,
               phi: list[float] | None = None) -> SplitData:
    """One task; ``images`` = per image a list of (label, detection score); φ = (value, 0)."""
    flat = [(i, *obj) for i, objs in enumerate(images) for obj in objs]
    n = len(flat)
    index = np.array([f[0] for f in flat], dtype=np.int64)
    in_task = np.ones(len(images), dtype=bool) if member is None else np.array(member)
    features = None if phi is None else np.stack([np.float32(phi), np.zeros(n, np.float32)], axis=1)
    return SplitData(
        tasks=(1,), image_ids=np.arange(10, 10 + len(images)), image_sizes=np.full((len(images), 2), 100.0),
        image_paths=None, image_index=index, object_ids=np.arange(n), class_ids=np.full(n, 62),
        boxes_xywh=np.array([[k, 0.0, 10.0, 10.0] for k in range(n)]), boxes=np.zeros((n, 4), np.float32),
        scores=np.array([f[2] for f in flat], dtype=np.float32),
        labels=np.array([[f[1]] for f in flat], dtype=np.float32), member=in_task[index][:, None],
        feature_rows=np.arange(n), features=features)


# image 0: preferred 0, 1, 2 and not 3, 4 -> C(3,2) = 3 pairs at 0.5 and 3 x 2 = 6 pairs at 1;
# image 1: one preferred object alone -> none; image 2: nothing preferred -> none;
# image 3: not in the task's list -> none.
PAIRS_WORLD = hand_split([[(1, 1), (1, 1), (1, 1), (0, 1), (0, 1)], [(1, 1)], [(0, 1), (0, 1)], [(1, 1), (0, 1)]],
                         member=[True, True, True, False])


def test_each_pair_counted_once() -> None:
    pairs = preference_pairs(PAIRS_WORLD)
    got = sorted(zip(pairs.first.tolist(), pairs.second.tolist(), pairs.target.tolist(), strict=True))
    assert got == [(0, 1, 0.5), (0, 2, 0.5), (0, 3, 1.0), (0, 4, 1.0), (1, 2, 0.5), (1, 3, 1.0), (1, 4, 1.0),
                   (2, 3, 1.0), (2, 4, 1.0)]


def test_an_epoch_is_minibatches_of_pairs() -> None:
    pairs = preference_pairs(PAIRS_WORLD)
    assert pair_steps(pairs, 32) == 1 and pair_steps(pairs, 4) == 3
    batches = list(iter_pair_batches(PAIRS_WORLD, pairs, 4, seed=0))
    assert [len(b.first) for b in batches] == [4, 4, 1]
    seen = sorted((int(b.rows[i]), int(b.rows[j])) for b in batches for i, j in zip(b.first, b.second, strict=True))
    assert seen == sorted(zip(pairs.first.tolist(), pairs.second.tolist(), strict=True))


def test_pairwise_loss_is_the_mean_over_pairs() -> None:
    pairs = preference_pairs(PAIRS_WORLD).take(np.array([0, 3]))  # (0, 1) at 0.5 and (0, 3) at 1
    batch = make_pair_batch(PAIRS_WORLD, pairs)
    assert isinstance(batch, PairBatch) and batch.n_images == 1
    r = torch.tensor([[2.0], [1.0], [0.0], [-1.0], [0.0]])
    sig = lambda x: 1 / (1 + math.exp(-x))  # noqa: E731
    expected = (-(0.5 * math.log(sig(1.0)) + 0.5 * math.log(1 - sig(1.0))) - math.log(sig(3.0))) / 2
    both = torch.stack([r, r])  # the two runs of twice() without dropout
    assert float(pairwise_loss(both, batch, "mean")) == pytest.approx(expected)
    assert float(pairwise_loss(both, batch, "sum")) == pytest.approx(2 * expected)
    # r_first comes from the first run, r_second from the second: (r0 - r1') = 2 - 3, (r0 - r3') = 2 - 3
    other = torch.stack([r, torch.full_like(r, 3.0)])
    expected = (-(0.5 * math.log(sig(-1.0)) + 0.5 * math.log(1 - sig(-1.0))) - math.log(sig(-1.0))) / 2
    assert float(pairwise_loss(other, batch, "mean")) == pytest.approx(expected)


def test_each_side_of_a_pair_gets_its_own_dropout_draw() -> None:
    calls = []

    def forward(module: object, batch: object) -> tuple[torch.Tensor, None]:
        calls.append(len(calls))
        return torch.full((2, 1), float(len(calls))), None

    main, aux = twice(forward)(None, None)
    assert calls == [0, 1] and aux is None and main[:, :, 0].tolist() == [[1.0, 1.0], [2.0, 2.0]]


def test_rank_scores_over_kept_detections() -> None:
    # one image of 4 detections, the last under 0.1: n = 3, ranks 3, 1, 2 -> c = 1/3, 1, 2/3; the last 0
    values = np.array([[0.2], [0.7], [0.5], [0.9]])
    scores = rank_scores(values, np.zeros(4, dtype=np.int64), keep=np.array([True, True, True, False]))
    assert scores[:, 0].tolist() == pytest.approx([1 / 3, 1.0, 2 / 3, 0.0])


def test_ranker_scores_on_a_three_detection_image_are_not_multiplied() -> None:
    # detections scoring 0.9, 0.3, 0.1 (kept: >= 0.1) and 0.05 (dropped); the rank value r is φ[0]
    data = hand_split([[(0, 0.9), (0, 0.3), (0, 0.1), (0, 0.05)]], phi=[0.2, 0.7, 0.5, 0.9])
    model, training = preset("ranker")
    ranker = GGNNEstimator(model=model, training=training)
    ranker._build((1,), 2)
    with torch.no_grad():
        ranker.modules_[0].head.weight.copy_(torch.tensor([[1.0, 0.0]]))
        ranker.modules_[0].head.bias.zero_()
    proba = ranker.predict_scores(data)
    assert proba[:, 0].tolist() == pytest.approx([1 / 3, 1.0, 2 / 3, 0.0])
    assert ranker.scores_are_final
    results = ranker.predict_results(data)[1]  # the dropped detection (c = 0) is no result
    assert [r["score"] for r in results] == pytest.approx([1 / 3, 1.0, 2 / 3])
    assert [r["score"] for r in task_results(data, proba[:, 0], 1)] == pytest.approx([0.3, 0.3, 0.2 / 3])


def test_ranker_is_trained_per_task_on_pairs(world: Path) -> None:
    train = load_split(world / "annotations", "train", features=world / "features.h5")
    model, training = preset("ranker")
    assert training.optimizer == "adam" and training.learning_rates == (1e-4,) * 3
    assert training.pairs_per_step == 32 and training.reduction == "mean"
    short = TrainConfig.from_dict({**training.to_dict(), "epochs": 1, "learning_rates": [1e-3]})
    ranker = GGNNEstimator(model=model, training=short).fit(train)
    assert ranker.task_groups_ == [(1,), (2,), (3,)]
    assert all(m.head.out_features == 1 for m in ranker.modules_)
    assert all(np.isfinite(loss) for loss in ranker.history_[0])
