"""Scene-context analysis (paper §5): retrieval accuracy by hand, and hᵀ above h⁰ on the demo world."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cocotasks.model import GGNNEstimator
from cocotasks.model.context_analysis import nearest_other_images, retrieval_accuracy, scene_context
from cocotasks.model.ggnn import GGNNConfig
from cocotasks.model.train import TrainConfig
from cocotasks.split import load_split


def test_neighbours_skip_the_querys_own_image():
    states = np.array([[0.0], [0.1], [1.0], [3.0]])
    image_index = np.array([0, 0, 1, 2])
    # object 0's nearest is object 1, but it shares image 0: the nearest of another image is 2
    assert nearest_other_images(states, image_index, 2).tolist() == [[2, 3], [2, 3], [1, 0], [2, 1]]


def test_accuracy_is_the_share_of_classes_predicted_right():
    scenes = np.zeros((3, 80), dtype=bool)
    scenes[0, [0, 1]] = True      # image 0: classes 0 and 1
    scenes[1, [0]] = True         # image 1: class 0 (differs from image 0 in one of 80 classes)
    scenes[2, [5, 6, 7]] = True   # image 2: differs from image 0 in 5 classes, from image 1 in 4
    states = np.array([[0.0], [1.0], [10.0]])
    image_index = np.array([0, 1, 2])
    # k = 1: 0 -> 1 (79/80), 1 -> 0 (79/80), 2 -> 1 (76/80)
    assert retrieval_accuracy(states, image_index, scenes, 1) == pytest.approx((79 + 79 + 76) / 240)


@pytest.mark.slow
def test_final_states_carry_the_scene_on_the_demo_world(tmp_path: Path):
    from cocotasks.demo.world import generate_world

    demo_world = generate_world(tmp_path / "world", images=1200, seed=0, progress=False)  # 900 train, 300 test
    # the GGNN on box + class input (no backbone features needed): h⁰ sees one object, hᵀ the image
    annotations = demo_world / "annotations"
    model = GGNNConfig(visual_input="box", aux_loss=False)
    training = replace(TrainConfig(), epochs=10, learning_rates=(0.05,) * 10, images_per_step=8)
    estimator = GGNNEstimator(model, training, seed=0).fit(load_split(annotations, "train"))
    test = load_split(annotations, "test")
    h0, hT = estimator.node_states(test)
    assert h0.shape == hT.shape == (test.n_objects, 128) and not np.allclose(h0, hT)
    table = scene_context(estimator, test)
    print(table.to_string())  # the figures of the closing note (pytest -s)
    assert (table["accuracy_hT"] > table["accuracy_h0"]).all()
    assert len(table) == 14 and table[["accuracy_h0", "accuracy_hT"]].stack().between(0.5, 1.0).all()


def test_no_module_of_the_model_face_shadows_an_exported_name() -> None:
    import importlib
    import pkgutil

    import cocotasks.model as face

    importlib.import_module("cocotasks.model.context_analysis")  # once imported, a module is an attribute
    assert not {m.name for m in pkgutil.iter_modules(face.__path__)} & set(face.__all__)
    assert callable(face.scene_context)
