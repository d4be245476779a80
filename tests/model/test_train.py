"""Losses by hand, the estimator contract, determinism, resuming, single-task and ranker modes."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from cocotasks.io.errors import CocoTasksError
from cocotasks.model.data import Batch
from cocotasks.model.ggnn import GGNNConfig
from cocotasks.model.ggnn_estimator import GGNNEstimator
from cocotasks.model.presets import PRESETS, TABLE_ROWS, preset
from cocotasks.model.train import TrainConfig, bce_loss, clip_threshold
from cocotasks.split import load_split

FAST = TrainConfig(epochs=2, learning_rates=(0.05, 0.01), images_per_step=8)


def _batch(labels: list[list[float]], member: list[list[bool]], segments: list[int]) -> Batch:
    n = len(segments)
    return Batch(rows=torch.arange(n), segments=torch.tensor(segments), n_images=max(segments) + 1,
                 classes=torch.zeros(n, dtype=torch.long), boxes=torch.zeros(n, 4), scores=torch.ones(n),
                 labels=torch.tensor(labels, dtype=torch.float32), member=torch.tensor(member))


def _bce(p: float, y: float) -> float:
    return -(y * math.log(p) + (1 - y) * math.log(1 - p))


def test_bce_is_per_image_mean_summed_over_member_tasks() -> None:
    batch = _batch([[1, 0], [0, 0], [1, 1]], [[True, False], [True, False], [True, True]], [0, 0, 1])
    logits = torch.zeros(3, 2)  # p = 0.5 everywhere
    ln2 = math.log(2)
    # image 0: task 1 only, mean over 2 objects = ln2; image 1: tasks 1 and 2 = 2 ln2
    assert float(bce_loss(logits, batch, "sum")) == pytest.approx(3 * ln2)
    assert float(bce_loss(logits, batch, "mean")) == pytest.approx(1.5 * ln2)
    logits = torch.tensor([[math.log(3), 0.0], [0.0, 0.0], [0.0, 0.0]])  # p = 0.75 for object 0
    expected = (_bce(0.75, 1) + ln2) / 2 + 2 * ln2
    assert float(bce_loss(logits, batch, "sum")) == pytest.approx(expected)


def test_clipping_bound_is_per_image() -> None:
    assert clip_threshold(TrainConfig(), 32) == 15 * 32
    assert clip_threshold(TrainConfig(reduction="mean"), 32) == 15
    assert clip_threshold(TrainConfig(images_per_step=1), 1) == 15


def test_training_config_checks() -> None:
    with pytest.raises(CocoTasksError, match="one rate per epoch"):
        TrainConfig(epochs=2)
    with pytest.raises(CocoTasksError, match="optimizer"):
        TrainConfig(optimizer="rmsprop")
    assert TrainConfig.from_dict(TrainConfig().to_dict()) == TrainConfig()


@pytest.fixture(scope="module")
def splits(world: Path) -> tuple:
    train = load_split(world / "annotations", "train", features=world / "features.h5")
    test = load_split(world / "annotations", "test", features=world / "features.h5")
    return train, test


def test_same_seed_same_model_and_loss_goes_down(splits: tuple) -> None:
    train, test = splits
    a = GGNNEstimator(training=FAST, seed=1).fit(train)
    b = GGNNEstimator(training=FAST, seed=1).fit(train)
    assert a.history_ == b.history_
    pa, pb = a.predict_scores(test), b.predict_scores(test)
    assert np.array_equal(pa, pb) and pa.shape == (test.n_objects, 3)
    assert ((pa > 0) & (pa < 1)).all()
    c = GGNNEstimator(training=FAST, seed=2).fit(train)
    assert not np.array_equal(pa, c.predict_scores(test))
    long = GGNNEstimator(training=replace(FAST, epochs=6, learning_rates=(0.05,) * 6), seed=1).fit(train)
    assert long.history_[-1][0] < long.history_[0][0]


def test_resume_gives_the_uninterrupted_result(splits: tuple) -> None:
    train, test = splits
    full = GGNNEstimator(training=FAST, seed=3).fit(train)
    states = []
    GGNNEstimator(training=FAST, seed=3).fit(train, callback=lambda e: states.append(e.state_dict()))
    first_epoch = {**states[0], "modules": states[0]["modules"], "optimizers": states[0]["optimizers"]}
    resumed = GGNNEstimator(training=FAST, seed=3, warm_start=True)
    resumed.load_state_dict(first_epoch)
    assert resumed.epochs_done_ == 1
    resumed.fit(train)
    assert resumed.history_ == full.history_
    assert np.array_equal(resumed.predict_scores(test), full.predict_scores(test))
    restored = GGNNEstimator.from_state_dict(full.state_dict())
    assert np.array_equal(restored.predict_scores(test), full.predict_scores(test))
    cold = GGNNEstimator(training=FAST, seed=3)  # without warm_start, fit starts again from scratch
    cold.load_state_dict(first_epoch)
    assert cold.fit(train).history_ == full.history_
    wrong = GGNNEstimator(training=FAST, seed=3, warm_start=True)
    wrong.load_state_dict(first_epoch)
    with pytest.raises(CocoTasksError, match="cannot resume"):
        wrong.fit(train.select_tasks([1, 2]))


def test_one_image_per_step_is_the_authors_scheme(splits: tuple, monkeypatch: pytest.MonkeyPatch) -> None:
    train, test = splits
    steps: list[int] = []
    step = torch.optim.SGD.step
    monkeypatch.setattr(torch.optim.SGD, "step", lambda self, *a, **k: (steps.append(1), step(self, *a, **k))[1])
    one = replace(FAST, epochs=1, learning_rates=(0.01,), images_per_step=1)
    single = GGNNEstimator(training=one).fit(train)
    assert len(steps) == train.n_images  # one optimiser step per training image
    steps.clear()
    batched = GGNNEstimator(training=replace(one, images_per_step=8)).fit(train)
    assert len(steps) == -(-train.n_images // 8)
    assert not np.allclose(single.predict_scores(test), batched.predict_scores(test))


def test_single_task_models_and_predict_on_fewer_tasks(splits: tuple) -> None:
    train, test = splits
    model, _ = preset("classifier")
    est = GGNNEstimator(model=model, training=FAST).fit(train)
    assert len(est.modules_) == 3 and len(est.history_[0]) == 3
    only3 = test.select_tasks([3])
    full = est.predict_scores(test)
    part = est.predict_scores(only3)
    assert part.shape == (only3.n_objects, 1)
    rows = np.searchsorted(test.object_ids, only3.object_ids)
    assert np.allclose(part[:, 0], full[rows, test.task_column(3)])


def test_every_table_row_fits_and_predicts(splits: tuple) -> None:
    train, test = splits
    assert set(PRESETS) == set(TABLE_ROWS)
    short = TrainConfig(epochs=1, learning_rates=(0.01,), images_per_step=16)
    same_class_pairs = [(i, j) for i in range(test.n_objects) for j in range(i + 1, test.n_objects)
                        if test.image_index[i] == test.image_index[j] and test.class_ids[i] == test.class_ids[j]]
    assert same_class_pairs
    for name, model in PRESETS.items():
        est = GGNNEstimator(model=model, training=short).fit(train)
        scores = est.predict_scores(test)
        assert len(est.modules_) == (1 if model.joint else 3), name
        if model.loss == "pairwise":  # per image, the ranks 1..n as 1 - (r - 1) / n
            for k in range(test.n_images):
                rows = test.image_index == k
                n = int(rows.sum())
                for col in range(3):
                    assert np.allclose(np.sort(scores[rows, col])[::-1], 1 - np.arange(n) / n), name
        else:
            assert ((scores > 0) & (scores < 1)).all(), name
        if model.visual_input == "none":  # same class in the same image: nothing to tell them apart
            assert all(np.allclose(scores[i], scores[j]) for i, j in same_class_pairs), name
        else:
            assert not all(np.allclose(scores[i], scores[j]) for i, j in same_class_pairs), name


def test_fusion_averages_main_and_auxiliary(splits: tuple) -> None:
    train, test = splits
    est = GGNNEstimator(training=FAST, seed=0).fit(train)
    fused = GGNNEstimator.from_state_dict({**est.state_dict(), "model": {**est.state_dict()["model"], "fusion": True}})
    plain, both = est.predict_scores(test), fused.predict_scores(test)
    assert not np.allclose(plain, both)
    module = est.modules_[0].eval()
    from cocotasks.model.data import make_batch
    batch = make_batch(test, np.arange(test.n_images))
    with torch.no_grad():
        main, aux = module(batch.phi, batch.classes, batch.scores, batch.segments, batch.n_images)
    assert np.allclose(both, ((torch.sigmoid(main) + torch.sigmoid(aux)) / 2).numpy(), atol=1e-6)


def test_unfitted_and_mismatched_use_is_refused(splits: tuple) -> None:
    train, test = splits
    with pytest.raises(CocoTasksError, match="not fitted"):
        GGNNEstimator().predict_scores(test)
    no_features = replace(train, features=None)
    with pytest.raises(CocoTasksError, match="needs features"):
        GGNNEstimator(training=FAST).fit(no_features)
    est = GGNNEstimator(model=GGNNConfig(visual_input="none", aux_loss=False), training=FAST).fit(no_features)
    assert est.predict_scores(replace(test, features=None)).shape == (test.n_objects, 3)


def test_stretched_schedule_holds_the_first_rate_longer():
    from cocotasks.model.train import TrainConfig

    paper = TrainConfig()
    assert paper.stretched(5).learning_rates == (1e-2, 1e-2, 1e-2, 1e-3, 1e-4)
    assert paper.stretched(2).learning_rates == (1e-2, 1e-4)
    assert paper.stretched(1).learning_rates == (1e-2,)
    assert TrainConfig(optimizer="adam", learning_rates=(1e-4,) * 3).stretched(4).learning_rates == (1e-4,) * 4
