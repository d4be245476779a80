"""Load benchmark of the annotation app on loopback: concurrent simulated annotators finish a campaign.

For SQLite and PostgreSQL (a throwaway server from Debian's binaries, or $COCOTASKS_TEST_PG_URL), the app
runs under gunicorn on 127.0.0.1; client threads log in and loop next job → submit until no job is left,
bounded by a time limit and a request count. Checked afterwards: every item has exactly K votes, the
database holds exactly what the clients sent (nothing lost or duplicated; some submits are sent twice
on purpose), and the export equals a majority computed here from the clients' own records.
Printed: p50/p95 latency of next-job and submit, submits per second, against the 50 ms p95 target.

    python benchmarks/bench_annotate.py [--annotators 32] [--images 60] [--tasks 4] [--backends sqlite,postgres]
                                        [--think-ms 0] [--time-limit 180]

``--think-ms 0`` (the default) sends requests back to back: a saturation test whose latency is
queueing (clients / throughput); ``--think-ms 500`` paces each simulated annotator.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import multiprocessing.synchronize
import random
import sys
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
from sqlalchemy import text

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cocotasks.annotate.export import export_campaign  # noqa: E402
from cocotasks.annotate.store import Store  # noqa: E402
from cocotasks.io.task_files import read_task_file  # noqa: E402
from tests.annotate.live import Client, gunicorn  # noqa: E402
from tests.annotate.pg import fresh_database, postgres_available, postgres_server  # noqa: E402
from tests.annotate.world import make_world  # noqa: E402

PASSWORD = "benchmark password"
TARGET_P95_MS = 50.0


def choose(rng: random.Random, job: dict) -> list[int]:
    """A simulated annotator: the first objects are likelier picks, so majorities of every kind occur."""
    ids = [o["id"] for o in job["objects"] if not o["crowd"]]
    odds = [0.8, 0.5, 0.25] + [0.1] * len(ids)
    return [a for a, p in zip(ids, odds, strict=False) if rng.random() < p]


def annotate_loop(
    port: int,
    name: str,
    seed: int,
    start: threading.Barrier,
    deadline: float,
    max_requests: int,
    think: float,
    log: dict,
) -> None:
    """Log in, wait for every client, then do jobs until none is left (or the deadline or request budget)."""
    rng = random.Random(seed)
    client = Client(port)
    try:
        client.login(name, PASSWORD)
    finally:
        start.wait()
    requests = 0
    while time.monotonic() < deadline and requests < max_requests:
        status, body, seconds = client.post_json("/api/next", {})
        requests += 1
        if status != 200:
            raise RuntimeError(f"{name}: next job answered HTTP {status}: {body}")
        log["next"].append(seconds)
        job = body["job"]
        if job is None:
            log["finished"].append(name)
            return
        if think:  # looking at the image before answering
            time.sleep(rng.uniform(0.5, 1.5) * think)
        chosen = choose(rng, job)
        payload = {
            "task": job["task"]["number"],
            "image_id": job["image"]["id"],
            "selected": chosen,
            "none": not chosen,
        }
        status, result, seconds = client.post_json("/api/submit", payload)
        requests += 1
        if status != 200:
            raise RuntimeError(f"{name}: submit answered HTTP {status}: {result}")
        log["submit"].append(seconds)
        if rng.random() < 0.05:  # a retry after a lost answer: same result, nothing duplicated
            status, again, _ = client.post_json("/api/submit", payload)
            requests += 1
            if status != 200 or again != result:
                raise RuntimeError(f"{name}: resubmission answered HTTP {status}: {again}")
        log["sent"].append((name, payload["task"], payload["image_id"], sorted(chosen)))


def client_process(
    port: int,
    annotators: list[tuple[int, str]],
    start: multiprocessing.synchronize.Barrier,
    deadline: float,
    max_requests: int,
    think: float,
    results: multiprocessing.Queue,
) -> None:
    """One process of simulated browsers, a thread each; puts its log (latencies, what was sent) on ``results``."""
    log: dict[str, list] = {"next": [], "submit": [], "sent": [], "finished": [], "errors": []}

    def guarded(seed: int, name: str) -> None:
        try:
            annotate_loop(port, name, seed, start, deadline, max_requests, think, log)
        except BaseException as exc:  # reported by the parent
            log["errors"].append(f"{name}: {exc!r}")

    threads = [threading.Thread(target=guarded, args=annotator) for annotator in annotators]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    results.put(log)


def server_times(access_log: Path) -> dict[str, np.ndarray]:
    """Milliseconds the server spent per request (gunicorn's %(D)s), per API endpoint."""
    times: dict[str, list[float]] = defaultdict(list)
    for line in access_log.read_text().splitlines():
        method, path, _status, micros = line.split()
        if method == "POST" and path in ("/api/next", "/api/submit"):
            times[path.rsplit("/", 1)[1]].append(int(micros) / 1000)
    return {endpoint: np.array(values) for endpoint, values in times.items()}


def independent_majority(sent: list, instances: dict, min_votes: int) -> dict[tuple[int, int], int]:
    """{(task, ann_id): 0|1} from the clients' own records and the instances file alone."""
    yes: dict[tuple[int, int], int] = defaultdict(int)
    for _name, task, _image, chosen in sent:
        for ann in chosen:
            yes[(task, ann)] += 1
    tasks = {task for _, task, _, _ in sent}
    return {(t, a["id"]): int(yes[(t, a["id"])] >= min_votes) for t in tasks for a in instances["annotations"]}


def run_backend(name: str, db_url: str, world: Path, workdir: Path, args: argparse.Namespace) -> dict:
    store = Store.create(db_url)
    store.import_campaign([world / "instances.json"], world / "lists", world / "images", progress=False)
    names = [f"annotator{n:02d}" for n in range(1, args.annotators + 1)]
    for user in names:
        store.add_user(user, "annotator", PASSWORD)
    workers, threads = (
        (args.sqlite_workers, args.sqlite_threads) if name == "sqlite" else (args.pg_workers, args.pg_threads)
    )
    items = _count_items(store)
    with gunicorn(db_url, workdir, workers, threads) as port:
        logs, wall = run_clients(port, names, items, args)
    log = {key: [v for part in logs for v in part[key]] for key in ("next", "submit", "sent", "finished", "errors")}
    if log["errors"]:
        raise RuntimeError(f"{name}: {len(log['errors'])} client errors, first: {log['errors'][0]}")
    k = store.annotators_per_item
    check_invariants(store, log["sent"], k, items)
    out = workdir / "export"
    export_campaign(store, out)
    instances = json.loads((world / "instances.json").read_text())
    expected = independent_majority(log["sent"], instances, 3)
    exported = {}
    for path in out.glob("task_*_*.json"):
        task = int(path.name.split("_")[1])
        for ann in read_task_file(path)["annotations"]:
            exported[(task, ann["id"])] = ann["category_id"]
    if exported != {key: v for key, v in expected.items() if key in exported} or len(exported) != 5 * items:
        raise RuntimeError(f"{name}: the export differs from the independent majority")
    store.close()
    ms = {endpoint: np.array(log[endpoint]) * 1000 for endpoint in ("next", "submit")}
    served = server_times(workdir / "access.log")
    return {
        "backend": name,
        "items": items,
        "submits": len(log["sent"]),
        "wall_s": wall,
        "submits_per_s": len(log["sent"]) / wall,
        "finished_clients": len(log["finished"]),
        **{f"{e}_p50_ms": float(np.percentile(v, 50)) for e, v in ms.items()},
        **{f"{e}_p95_ms": float(np.percentile(v, 95)) for e, v in ms.items()},
        **{f"{e}_server_p95_ms": float(np.percentile(v, 95)) for e, v in served.items()},
        **{f"{e}_server_p50_ms": float(np.percentile(v, 50)) for e, v in served.items()},
        "server": f"gunicorn {workers} workers × {threads} threads",
    }


def run_clients(port: int, names: list[str], items: int, args: argparse.Namespace) -> tuple[list[dict], float]:
    """Simulated browsers against the server on ``port``; their logs and the campaign's wall time."""
    deadline = time.monotonic() + args.time_limit  # the login phase counts against the limit too
    # the simulated browsers run in several processes, so that client-side Python does not queue
    # every response behind one interpreter lock
    context = multiprocessing.get_context("spawn")
    barrier = context.Barrier(len(names) + 1)
    results = context.Queue()
    groups = [list(enumerate(names))[g :: args.client_processes] for g in range(args.client_processes)]
    clients = [
        context.Process(
            target=client_process,
            args=(port, group, barrier, deadline, 4 * items + 10, args.think_ms / 1000, results),
        )
        for group in groups
        if group
    ]
    for c in clients:
        c.start()
    try:
        barrier.wait(timeout=args.time_limit)  # logins (password hashing) are not part of the timed campaign
        began = time.perf_counter()
        logs = [results.get(timeout=max(1.0, deadline - time.monotonic() + 30)) for _ in clients]
        return logs, time.perf_counter() - began
    finally:
        for c in clients:
            c.join(timeout=30)


def _count_items(store: Store) -> int:
    with store.engine.connect() as conn:
        return conn.execute(text("SELECT COUNT(*) FROM items")).scalar_one()


def check_invariants(store: Store, sent: list, k: int, items: int) -> None:
    """Exactly K votes per item, no lease left, and the database equals what the clients sent."""
    audit = store.audit()
    per_item = audit.votes_per_item
    if len(per_item) != items or any(done != k or n != k for done, n in per_item):
        raise RuntimeError(f"not every item has exactly {k} votes: {sorted(set(per_item))}")
    if audit.leases:
        raise RuntimeError(f"{audit.leases} leases left over")
    if audit.choices != sorted(sent):
        raise RuntimeError("the stored submissions differ from what the clients sent")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--annotators", type=int, default=32)
    parser.add_argument("--images", type=int, default=60)
    parser.add_argument("--tasks", type=int, default=4, help="tasks per image (items = images × tasks)")
    parser.add_argument("--time-limit", type=float, default=180.0, help="seconds per backend")
    parser.add_argument("--backends", default="sqlite,postgres")
    parser.add_argument(
        "--think-ms",
        type=float,
        default=0.0,
        help="mean pause before each answer (0: back-to-back requests, the saturation test)",
    )
    parser.add_argument("--sqlite-workers", type=int, default=1, help="1: SQLite writes queue in one process")
    parser.add_argument("--sqlite-threads", type=int, default=16)
    parser.add_argument("--pg-workers", type=int, default=2)
    parser.add_argument("--pg-threads", type=int, default=8)
    parser.add_argument("--client-processes", type=int, default=4, help="processes the simulated browsers run in")
    args = parser.parse_args()
    results = []
    with tempfile.TemporaryDirectory(prefix="bench-annotate-") as tmp:
        root = Path(tmp)
        make_world(root / "world", images=args.images, tasks=tuple(range(1, args.tasks + 1)))
        for backend in args.backends.split(","):
            workdir = root / backend
            workdir.mkdir()
            if backend == "sqlite":
                results.append(run_backend("sqlite", str(workdir / "campaign.db"), root / "world", workdir, args))
            elif backend == "postgres":
                if not postgres_available():
                    print("postgres: skipped (no server binaries and no COCOTASKS_TEST_PG_URL)")
                    continue
                with postgres_server() as server_url:
                    results.append(run_backend("postgres", fresh_database(server_url), root / "world", workdir, args))
            else:
                parser.error(f"unknown backend {backend!r}")
    pace = f"think time ≈{args.think_ms:.0f} ms per job" if args.think_ms else "no think time (saturation)"
    print(f"\n{args.annotators} concurrent annotators, loopback, K=5, {pace}; target p95 ≤ {TARGET_P95_MS:.0f} ms")
    print("latency as the clients see it (queueing included) | time spent in the server (gunicorn %(D)s)")
    print(
        f"{'backend':<9} {'items':>5} {'submits':>7} {'next p50/p95':>13} {'submit p50/p95':>15} "
        f"{'| server next':>14} {'server submit':>14} {'submits/s':>9}  target  server"
    )
    for r in results:
        met = r["next_p95_ms"] <= TARGET_P95_MS and r["submit_p95_ms"] <= TARGET_P95_MS
        print(
            f"{r['backend']:<9} {r['items']:>5} {r['submits']:>7} "
            f"{r['next_p50_ms']:>6.1f}/{r['next_p95_ms']:<6.1f} {r['submit_p50_ms']:>7.1f}/{r['submit_p95_ms']:<7.1f} "
            f"| {r['next_server_p50_ms']:>5.1f}/{r['next_server_p95_ms']:<6.1f} "
            f"{r['submit_server_p50_ms']:>6.1f}/{r['submit_server_p95_ms']:<6.1f} {r['submits_per_s']:>9.1f}  "
            f"{'met' if met else 'MISSED':<6}  {r['server']}"
        )
    print("invariants: every item exactly 5 votes, stored == sent, export == independent majority: OK")


if __name__ == "__main__":
    main()
