"""Load benchmark of the annotation app on loopback: concurrent simulated annotators finish a campaign.

For SQLite and PostgreSQL (a throwaway server from Debian's binaries, or $COCOTASKS_TEST_PG_URL), the app
runs under gunicorn on 127.0.0.1; client threads log in and loop next job → submit until no job is left,
bounded by a time limit and a request count. Checked afterwards: every item has exactly K votes, the
database holds exactly what the clients sent (nothing lost or duplicated; some submits are sent twice
on purpose), and the export equals a majority computed here from the clients' own records.
Printed: p50/p95 latency of next-job and submit, submits per second, against the 50 ms p95 target; and,
in the same run, the framework floor (a trivial Flask endpoint under the same gunicorn, called by the
same clients) with each backend's throughput as a share of it.

    python benchmarks/bench_annotate.py [--annotators 32] [--images 60] [--tasks 4] [--backends sqlite,postgres]
                                        [--think-ms 0] [--time-limit 180] [--servers 1] [--sweep 1x8,1x16,2x8]

``--servers 2`` runs two app servers (gunicorn instances) on the one database, annotators split between
them; ``--sweep`` measures several workers × threads shapes on every backend.

``--think-ms 0`` (the default) sends requests back to back: a saturation test whose latency is
queueing (clients / throughput); ``--think-ms 500`` paces each simulated annotator.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import multiprocessing
import multiprocessing.synchronize
import os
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
HUMAN_SECONDS_PER_JOB = 10.0  # looking at an image and clicking its objects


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
    ports: list[int],
    annotators: list[tuple[int, str]],
    start: multiprocessing.synchronize.Barrier,
    deadline: float,
    max_requests: int,
    think: float,
    results: multiprocessing.Queue,
) -> None:
    """One process of simulated browsers, a thread each; puts its log (latencies, what was sent) on ``results``.

    Annotator ``n`` talks to the server on ``ports[n % len(ports)]``.
    """
    log: dict[str, list] = {"next": [], "submit": [], "sent": [], "finished": [], "errors": []}

    def guarded(seed: int, name: str) -> None:
        try:
            annotate_loop(ports[seed % len(ports)], name, seed, start, deadline, max_requests, think, log)
        except BaseException as exc:  # reported by the parent
            log["errors"].append(f"{name}: {exc!r}")

    threads = [threading.Thread(target=guarded, args=annotator) for annotator in annotators]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    results.put(log)


def server_times(access_logs: list[Path]) -> dict[str, np.ndarray]:
    """Milliseconds the servers spent per request (gunicorn's %(D)s), per API endpoint."""
    times: dict[str, list[float]] = defaultdict(list)
    for line in (line for log in access_logs for line in log.read_text().splitlines()):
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


def run_backend(
    name: str, db_url: str, world: Path, workdir: Path, args: argparse.Namespace, shape: tuple[int, int]
) -> dict:
    """One campaign on one database through ``args.servers`` servers of ``shape`` (workers, threads)."""
    store = Store.create(db_url)
    store.import_campaign([world / "instances.json"], world / "lists", world / "images", progress=False)
    names = [f"annotator{n:02d}" for n in range(1, args.annotators + 1)]
    for user in names:
        store.add_user(user, "annotator", PASSWORD)
    workers, threads = shape
    items = _count_items(store)
    with contextlib.ExitStack() as stack:
        ports = [
            stack.enter_context(gunicorn(db_url, _folder(workdir / f"server{n}"), workers, threads))
            for n in range(1, args.servers + 1)
        ]
        logs, wall = run_clients(ports, names, items, args)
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
    served = server_times(sorted(workdir.glob("server*/access.log")))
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
        "requests_per_s": (len(log["next"]) + len(log["submit"])) / wall,
        "server": f"{args.servers} × gunicorn {workers} workers × {threads} threads",
    }


def _folder(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    return path


def run_clients(ports: list[int], names: list[str], items: int, args: argparse.Namespace) -> tuple[list[dict], float]:
    """Simulated browsers against the servers on ``ports``; their logs and the campaign's wall time."""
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
            args=(ports, group, barrier, deadline, 4 * items + 10, args.think_ms / 1000, results),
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


def floor_process(
    port: int, threads: int, requests: int, start: multiprocessing.synchronize.Barrier, results: multiprocessing.Queue
) -> None:
    """``threads`` keep-alive clients sending ``requests`` back-to-back calls each; latencies go on ``results``."""
    seconds: list[float] = []

    def loop() -> None:
        client = Client(port)
        start.wait()
        for _ in range(requests):
            status, _, took = client.post_json("/api/next", {})
            if status != 200:
                raise RuntimeError(f"the trivial endpoint answered HTTP {status}")
            seconds.append(took)

    pool = [threading.Thread(target=loop) for _ in range(threads)]
    for t in pool:
        t.start()
    for t in pool:
        t.join()
    results.put(seconds)


def run_floor(workdir: Path, workers: int, threads: int, args: argparse.Namespace) -> dict:
    """The framework floor: a trivial Flask endpoint under the same gunicorn, called by the same client processes."""
    context = multiprocessing.get_context("spawn")
    per_process = [len(range(g, args.annotators, args.client_processes)) for g in range(args.client_processes)]
    per_process = [n for n in per_process if n]
    barrier = context.Barrier(sum(per_process) + 1)
    results = context.Queue()
    with gunicorn("sqlite://", _folder(workdir), workers, threads, app="floor_app:app", ready_path="/api/next") as port:
        clients = [
            context.Process(target=floor_process, args=(port, n, args.floor_requests, barrier, results))
            for n in per_process
        ]
        for c in clients:
            c.start()
        try:
            barrier.wait(timeout=args.time_limit)
            began = time.perf_counter()
            latencies = [s for _ in clients for s in results.get(timeout=args.time_limit)]
            wall = time.perf_counter() - began
        finally:
            for c in clients:
                c.join(timeout=30)
    ms = np.array(latencies) * 1000
    return {"requests_per_s": len(latencies) / wall, "p50_ms": float(np.percentile(ms, 50)),
            "p95_ms": float(np.percentile(ms, 95)), "server": f"gunicorn {workers} workers × {threads} threads"}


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
    parser.add_argument("--sqlite-threads", type=int, default=4, help="4: best of 1x4, 1x16, 2x8 in a --sweep")
    parser.add_argument("--pg-workers", type=int, default=2)
    parser.add_argument("--pg-threads", type=int, default=8, help="2x8: best of 1x4, 1x16, 2x8 in a --sweep")
    parser.add_argument("--client-processes", type=int, default=4, help="processes the simulated browsers run in")
    parser.add_argument("--servers", type=int, default=1, help="app servers (gunicorn instances) on one database")
    parser.add_argument(
        "--sweep", default=None, help="workers×threads shapes to measure on every backend, e.g. 1x8,1x16,2x8"
    )
    parser.add_argument(
        "--floor-requests", type=int, default=100, help="calls per client to the trivial endpoint (0: no floor)"
    )
    args = parser.parse_args()
    results = []
    floor = None
    with tempfile.TemporaryDirectory(prefix="bench-annotate-") as tmp:
        root = Path(tmp)
        if args.floor_requests:
            floor = run_floor(root / "floor", args.sqlite_workers, args.sqlite_threads, args)
        make_world(root / "world", images=args.images, tasks=tuple(range(1, args.tasks + 1)))
        for backend in args.backends.split(","):
            if backend not in ("sqlite", "postgres"):
                parser.error(f"unknown backend {backend!r}")
            if backend == "postgres" and not postgres_available():
                print("postgres: skipped (no server binaries and no COCOTASKS_TEST_PG_URL)")
                continue
            default = f"{args.sqlite_workers}x{args.sqlite_threads}" if backend == "sqlite" else (
                f"{args.pg_workers}x{args.pg_threads}"
            )
            for shape in (args.sweep or default).split(","):
                workers, threads = (int(v) for v in shape.split("x"))
                workdir = _folder(root / f"{backend}-{workers}x{threads}")
                with contextlib.ExitStack() as stack:
                    if backend == "sqlite":
                        url = str(workdir / "campaign.db")
                    else:
                        url = fresh_database(stack.enter_context(postgres_server()))
                    results.append(run_backend(backend, url, root / "world", workdir, args, (workers, threads)))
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
    if floor is not None:
        print(
            f"framework floor (trivial Flask endpoint, {floor['server']}, same clients): "
            f"{floor['requests_per_s']:.0f} requests/s, p50/p95 {floor['p50_ms']:.1f}/{floor['p95_ms']:.1f} ms"
        )
        for r in results:
            share = r["requests_per_s"] / floor["requests_per_s"]
            per_core = r["requests_per_s"] / (os.cpu_count() or 1) * HUMAN_SECONDS_PER_JOB / 2
            print(
                f"{r['backend']} ({r['server']}): {r['requests_per_s']:.0f} requests/s = {share:.2f}× the floor "
                f"(goal ≥ 0.5×); at a human pace of one job per {HUMAN_SECONDS_PER_JOB:.0f} s (2 requests), "
                f"≈{per_core:.0f} annotators per core"
            )


if __name__ == "__main__":
    main()
