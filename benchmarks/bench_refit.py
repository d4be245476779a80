"""What one refit of the stop rule's annotator model costs a server at a campaign's size: read, fit, store, reconcile.

A generated campaign of ``--images`` × ``--tasks`` items (4 selectable objects each), every item voted on by
``--votes`` annotators (``submit_many``), the stop rule on (K 2, M 7, C 0.99); timed, best of 3, is
:func:`cocotasks.annotate.refit.refit` forced: every counted vote read through the one filter, Dawid–Skene
fitted, the model stored and the items whose state changed moved. The time a refit takes, against the votes
between refits (``REFIT_EVERY_VOTES``, ``REFIT_GROWTH``), is what the refit thread costs the server.

    python benchmarks/bench_refit.py [--images 1000] [--tasks 14] [--votes 3] [--backend sqlite|postgres]
"""

from __future__ import annotations

import argparse
import contextlib
import random
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cocotasks.annotate.accounts import add_annotators  # noqa: E402
from cocotasks.annotate.campaign import Campaign  # noqa: E402
from cocotasks.annotate.db import read_tx, rows  # noqa: E402
from cocotasks.annotate.importer import import_campaign  # noqa: E402
from cocotasks.annotate.refit import REFIT_EVERY_VOTES, REFIT_GROWTH, refit  # noqa: E402
from cocotasks.annotate.submissions import set_redundancy, submit_many  # noqa: E402
from tests.annotate.pg import fresh_database, postgres_server  # noqa: E402
from tests.annotate.world import make_world  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--images", type=int, default=1000)
    parser.add_argument("--tasks", type=int, default=14)
    parser.add_argument("--votes", type=int, default=3, help="annotators per item")
    parser.add_argument("--backend", choices=("sqlite", "postgres"), default="sqlite")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-refit-") as tmp, contextlib.ExitStack() as stack:
        root = Path(tmp)
        make_world(root / "world", images=args.images, tasks=tuple(range(1, args.tasks + 1)))
        server = stack.enter_context(postgres_server()) if args.backend == "postgres" else None
        store = Campaign.create(fresh_database(server) if server else str(root / "campaign.db"), 2)
        import_campaign(store.engine, [root / "world" / "instances.json"], root / "world" / "lists",
                        root / "world" / "images", progress=False)
        set_redundancy(store.engine, 2, 7, None, 0.99)
        rng = random.Random(1)
        with read_tx(store.engine) as conn:
            items = rows(conn, "SELECT task, image_id FROM items ORDER BY id")
            objects: dict[int, list[int]] = {}
            for ann_id, image_id in rows(conn, "SELECT id, image_id FROM objects WHERE iscrowd = 0 ORDER BY id"):
                objects.setdefault(image_id, []).append(ann_id)
        for user in add_annotators(store.engine, args.votes):
            submit_many(store, user.id, [(t, i, [a for a in objects[i] if rng.random() < 0.3]) for t, i in items])
        times = []
        for _ in range(3):
            began = time.perf_counter()
            done = refit(store.engine, force=True)
            times.append(time.perf_counter() - began)
        store.close()
    votes = done["votes"]
    print(f"{args.backend}: {len(items)} items, {votes} counted votes: a refit (read, fit, store, reconcile) takes "
          f"{min(times):.2f} s (best of 3; {', '.join(f'{t:.2f}' for t in times)})")
    apart = max(REFIT_EVERY_VOTES, REFIT_GROWTH * votes)
    print(f"refits every {REFIT_EVERY_VOTES} votes or {REFIT_GROWTH:.0%} more: at this size one every {apart:.0f} "
          f"votes, {1000 * min(times) / apart:.3f} ms of refit per vote")


if __name__ == "__main__":
    main()
