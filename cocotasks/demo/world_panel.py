"""The demo world's simulated annotator panel, able to vote on any (task, image) of a generated world.

The world votes on its own task lists when it is generated; the demo pipeline samples its own lists
and asks the same panel, through :class:`WorldPanel`, for the votes it then submits to the campaign store.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from cocotasks.demo.classes import demo_classes
from cocotasks.demo.preferences import Instance, decision_gap, preferred
from cocotasks.demo.simulated_annotators import Annotator, cast_votes
from cocotasks.io.errors import input_error
from cocotasks.io.jsonio import load_json


def vote_on_image(seed: int, panel: Sequence[Annotator], task: int, image_id: int, ann_ids: Sequence[int],
                  objects: Sequence[Instance]) -> dict[str, dict[int, int]]:
    """Every panel member's votes on the votable objects of one image for one task (deterministic)."""
    rng = np.random.default_rng([seed, 3, task, image_id])
    distractor = [demo_classes()[o.category].kind == "distractor" for o in objects]
    return cast_votes(rng, panel, task, ann_ids, preferred(task, objects), decision_gap(task, objects), distractor)


class WorldPanel:
    """The annotators of a generated world with the hidden attributes of its objects."""

    def __init__(self, seed: int, panel: list[Annotator], attributes: dict[int, Instance]) -> None:
        self.seed = seed
        self.panel = panel
        self.attributes = attributes

    @classmethod
    def load(cls, world_dir: str | Path) -> WorldPanel:
        """Read ``world.json`` of a world written by ``cocotasks demo-world``."""
        path = Path(world_dir) / "world.json"
        doc = load_json(path)
        for key in ("seed", "annotators", "attributes"):
            if key not in doc:
                raise input_error(path, key, "missing field (not a demo world?)")
        kinds = doc.get("unreliable", {})
        panel = [Annotator(name, rate, kinds.get(name, "careful")) for name, rate in doc["annotators"].items()]
        attributes = {int(k): Instance(v["category"], v["size"], v["material"], v["state"])
                      for k, v in doc["attributes"].items()}
        return cls(doc["seed"], panel, attributes)

    @property
    def names(self) -> list[str]:
        """Annotator names, in panel order."""
        return [a.name for a in self.panel]

    def truth(self, task: int, ann_ids: Sequence[int]) -> list[bool]:
        """The hidden answer: whether a careful person would choose each of these objects of one image."""
        return preferred(task, [self.attributes[a] for a in ann_ids])

    def votes(self, task: int, image_id: int, ann_ids: Sequence[int]) -> dict[str, dict[int, int]]:
        """The panel's votes on the given (non-crowd) objects of one image for ``task``."""
        return vote_on_image(self.seed, self.panel, task, image_id, ann_ids, [self.attributes[a] for a in ann_ids])
