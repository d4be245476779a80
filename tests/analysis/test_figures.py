"""The by-class pie reads cleanly: no two labels overlap, however many small classes there are."""

from __future__ import annotations

import itertools

import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg

from cocotasks.analysis.figures import chosen_by_class_figure

# task 4 of the demo world: two large classes and many slices of 2–5 % (skateboard, surfboard, …)
COUNTS = {48: 30, 50: 20, 41: 5, 42: 5, 35: 4, 39: 4, 40: 3, 38: 3, 44: 3, 46: 2, 28: 2, 34: 2}


def test_pie_labels_do_not_overlap_and_every_class_is_named():
    rows = [{"task": 4, "coco_category_id": c, "preferred": 1} for c, n in COUNTS.items() for _ in range(n)]
    fig = chosen_by_class_figure(pd.DataFrame(rows), [4], {4: "get potatoes out of fire"})
    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw(renderer)
    ax = fig.axes[0]
    shown = [t for t in ax.texts if t.get_text()]
    boxes = [t.get_window_extent(renderer) for t in shown]
    # only slices of at least 6 % carry a percentage: fork, spoon, skateboard and surfboard (5 of 83), other
    assert sorted(t.get_text() for t in shown) == ["24%", "36%", "6%", "6%", "7%"]
    assert not any(a.overlaps(b) for a, b in itertools.combinations(boxes, 2))
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend[:2] == ["fork (36%)", "spoon (24%)"] and "skateboard (6%)" in legend
    assert legend[-1].startswith("other (")  # classes under 3 % pooled


def test_preferred_per_image_histogram_has_whole_number_ticks():
    from cocotasks.analysis.figures import preferred_per_image_figure

    # 3 images: 1 preferred object, 2, none -> bars of height 1: matplotlib would tick 0, 0.2, ... 1.0
    objects = pd.DataFrame({"task": [2, 2, 2], "image_id": [1, 2, 2], "preferred": [1, 1, 1]})
    images = pd.DataFrame({"task": [2, 2, 2], "image_id": [1, 2, 3]})
    fig = preferred_per_image_figure(objects, images, [2], {2: "sit comfortably"})
    FigureCanvasAgg(fig).draw()
    ticks = fig.axes[0].get_yticks()
    assert len(ticks) >= 2 and all(float(t).is_integer() for t in ticks)
