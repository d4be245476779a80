"""End-to-end fine-tuning on CPU: a few steps through a randomly initialised backbone."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from click.testing import CliRunner

from cocotasks.cli import cli
from cocotasks.io.errors import CocoTasksError
from cocotasks.model.finetune import FinetuneConfig
from cocotasks.model.ggnn import GGNNConfig
from cocotasks.model.ggnn_estimator import GGNNEstimator
from cocotasks.model.train import TrainConfig
from cocotasks.split import load_split

TINY = FinetuneConfig(weights="MobileNet_V2_Weights.IMAGENET1K_V1", pretrained=False, crop_size=32, workers=0)
STEPS = TrainConfig(epochs=1, learning_rates=(0.01,), images_per_step=4)


def test_finetuning_updates_the_backbone_and_batchnorm_weights_but_not_statistics(image_world: Path) -> None:
    train = load_split(image_world / "annotations", "train", images_dir=image_world / "images")
    est = GGNNEstimator(training=STEPS, finetune=TINY, seed=0, warm_start=True)
    est._build(train.tasks, None)
    before = {k: v.clone() for k, v in est.modules_[0].backbone.state_dict().items()}
    est.fit(train)  # warm start: goes on from the network built above
    after = est.modules_[0].backbone.state_dict()
    # the last convolution (next to the GGNN) learns; a random deep start passes little gradient further
    assert not torch.equal(before["features.18.0.weight"], after["features.18.0.weight"])
    stats = [k for k in before if k.endswith("running_mean")]
    assert stats and all(torch.equal(before[k], after[k]) for k in stats)
    # BatchNorm affine weights train, as the authors' (only the running statistics are frozen)
    # (from a random start their gradient is too small to move a float32 1.0: check the gradient and the optimiser)
    norm = est.modules_[0].backbone.features[18][1]
    optimised = {id(p) for group in est.optimizers_[0].param_groups for p in group["params"]}
    assert norm.weight.requires_grad and id(norm.weight) in optimised and id(norm.bias) in optimised
    assert norm.weight.grad is not None and float(norm.weight.grad.abs().sum()) > 0
    test = load_split(image_world / "annotations", "test", images_dir=image_world / "images")
    proba = est.predict_scores(test)
    assert proba.shape == (test.n_objects, 3) and np.isfinite(proba).all()
    restored = GGNNEstimator.from_state_dict(est.state_dict())
    assert np.allclose(restored.predict_scores(test), proba, atol=1e-6)


def test_finetuning_needs_images_and_visual_input(image_world: Path) -> None:
    train = load_split(image_world / "annotations", "train")
    with pytest.raises(CocoTasksError, match="needs the images"):
        GGNNEstimator(training=STEPS, finetune=TINY).fit(train)
    with pytest.raises(CocoTasksError, match="visual_input"):
        GGNNEstimator(GGNNConfig(visual_input="box", aux_loss=False), STEPS, finetune=TINY)._build((1,), None)


def test_train_command_with_finetune_flag(image_world: Path, tmp_path: Path) -> None:
    config = tmp_path / "run.toml"
    config.write_text(
        f'[data]\nannotations = "{image_world / "annotations"}"\nimages = "{image_world / "images"}"\n'
        "[training]\nepochs = 1\nlearning_rates = [0.01]\nimages_per_step = 4\n"
        '[finetune]\nweights = "MobileNet_V2_Weights.IMAGENET1K_V1"\npretrained = false\ncrop_size = 32\nworkers = 0\n')
    result = CliRunner().invoke(cli, ["train", "--config", str(config), "--out", str(tmp_path / "run"), "--finetune"])
    assert result.exit_code == 0, f"{result.output}{result.exception!r}"
    result = CliRunner().invoke(cli, ["predict", "--checkpoint", str(tmp_path / "run" / "checkpoint_epoch1.pt"),
                                      "--annotations", str(image_world / "annotations"),
                                      "--images", str(image_world / "images"), "--out", str(tmp_path / "p")])
    assert result.exit_code == 0, f"{result.output}{result.exception!r}"
    assert len(list((tmp_path / "p").glob("task_*_test.json"))) == 3


def test_crop_pair_batches_are_the_rankers_minibatches_reading_each_image_once(
        image_world: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import cocotasks.model.finetune as finetune
    from cocotasks.model.ranker_pairs import iter_pair_batches, preference_pairs

    train = load_split(image_world / "annotations", "train", images_dir=image_world / "images").select_tasks([1])
    pairs = preference_pairs(train)
    read = []
    real = finetune.read_rgb
    monkeypatch.setattr(finetune, "read_rgb", lambda path: read.append(path) or real(path))
    dataset = finetune.CropPairBatches(train, pairs, 5, 32, seed=3)
    plain = list(iter_pair_batches(train, pairs, 5, seed=3))
    assert len(dataset) == len(plain) == -(-len(pairs) // 5) > 1
    for k, expected in enumerate(plain):
        del read[:]
        batch = dataset[k]
        for name in ("rows", "segments", "first", "second", "column", "target"):
            assert torch.equal(getattr(batch, name), getattr(expected, name))
        rows = batch.rows.numpy()
        images = np.unique(train.image_index[np.concatenate([rows[batch.first], rows[batch.second]])])
        assert batch.images.tolist() == images.tolist() == np.unique(train.image_index[rows]).tolist()
        assert read == [str(train.image_paths[i]) for i in images]  # each of its images read once, in batch order
        assert batch.crops.shape == (len(rows), 3, 32, 32)
