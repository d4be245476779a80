"""Load benchmark of the annotation app on loopback: concurrent simulated annotators finish a campaign.

For SQLite and PostgreSQL (a throwaway server from Debian's binaries, or $COCOTASKS_TEST_PG_URL), the app
runs under gunicorn on 127.0.0.1; client threads log in and loop next job → submit until no job is left,
bounded by a time limit and a request count. Checked afterwards: every item has exactly K votes, the
database holds exactly what the clients sent (nothing lost or duplicated; some submits are sent twice
on purpose), and the export equals a majority computed here from the clients' own records.
Printed: p50/p95 latency of next-job and submit, submits per second, against the p95 target (50 ms back to back,
20 ms at a human pace with --think-ms). As the annotation page does, each submit asks for the next job in its own
answer (one request a job; next is then each annotator's first job); ``--separate-next`` sends /api/next after
each submit instead (two requests a job, as the page did before).

In the same run, for every gunicorn shape of ``--configs`` (workers × threads), the framework floor:
a trivial Flask endpoint (``floor_app.py``) under the same gunicorn settings, hit by the same client
processes with as many requests as the campaign took; the sweep table puts the annotation server's
requests per second beside the floor's (goal: at least half). The latency table shows each backend
under the shape ``cocotasks annotate serve`` picks by default. ``--servers 2`` runs two gunicorn
instances (distinct ports, no control socket) against the one database, annotators spread over both;
the invariants are checked the same way. The server's CPU time per job (logins left out) gives how many
annotators at the run's pace one core serves; the sweep also puts its CPU time per API request beside the
floor's (less load-dependent than requests per second: the clients, and PostgreSQL, share the cores).

    python benchmarks/bench_annotate.py [--annotators 32] [--images 60] [--tasks 4] [--backends sqlite,postgres]
                                        [--think-ms 0] [--time-limit 180] [--configs 1x4,1x8,2x2,2x4,2x8] [--servers 1]
                                        [--rounds 1] [--separate-next]

``--think-ms 0`` (the default) sends requests back to back: a saturation test whose latency is
queueing (clients / throughput); ``--think-ms 500`` paces each simulated annotator.

``--rounds N`` runs each backend's campaign N times (for each shape, one after the other) and prints, per backend
and shape, the median and range of the rounds' p95s and in how many rounds both met the target: on a machine whose speed
varies from minute to minute one round's p95 says little.

``--fault kill`` kills the first server (gunicorn's master and its workers, ``kill -9``) ``--fault-after``
seconds into the campaign and starts it again on its port; ``--fault pg-restart`` restarts PostgreSQL
(a fast shutdown: connections cut) instead. Clients then retry a request the server did not answer or
answered 503 (never a 500: that fails the run), and the invariants are checked as usual: no acknowledged vote
lost, nothing duplicated. A campaign stopped by ``--time-limit`` before its end (e.g. ``--images 3600
--tasks 14``: 50,400 items) is checked as far as it went: at most K votes per item, each item's count equal
to its stored votes, the stored count of open items equal to a recount, stored == sent, export == majority.

``--stop-confidence C`` (with ``--annotators-per-item K --max-annotators-per-item M``) runs the campaign with
stop when confident on (the servers refit the annotator model as votes arrive, in their own threads): checked,
every item between K and M votes (none past M), stored == sent, the stored count of open items equal to a
recount (a refit after the last job may reopen items), and the Dawid–Skene export (the rule's model) equal to
the same model fitted here on the clients' own records and the instances file.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import dataclasses
import functools
import http.client
import json
import multiprocessing
import multiprocessing.synchronize
import os
import random
import signal
import socket
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from sqlalchemy import text
from tqdm import tqdm
from werkzeug.security import generate_password_hash

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cocotasks.annotate.accounts import add_user  # noqa: E402
from cocotasks.annotate.audit import audit_campaign  # noqa: E402
from cocotasks.annotate.campaign import Campaign  # noqa: E402
from cocotasks.annotate.export import campaign_report, export_campaign  # noqa: E402
from cocotasks.annotate.importer import import_campaign  # noqa: E402
from cocotasks.annotate.serve import serve_shape  # noqa: E402
from cocotasks.annotate.submissions import set_redundancy  # noqa: E402
from cocotasks.io.task_files import read_task_file  # noqa: E402
from cocotasks.stopping import fit_model, posterior  # noqa: E402
from cocotasks.vote_table import expand_ballots  # noqa: E402
from tests.annotate.live import Client, gunicorn  # noqa: E402
from tests.annotate.pg import fresh_database, postgres_available, postgres_server, restart_postgres  # noqa: E402
from tests.annotate.world import make_world  # noqa: E402

PASSWORD = "benchmark password"
TARGET_P95_MS = 50.0  # back-to-back requests (saturation)
PACED_TARGET_P95_MS = 20.0  # at a human pace (--think-ms)
SWEEP = ((1, 4), (1, 8), (2, 2), (2, 4), (2, 8))  # gunicorn workers × threads tried by default


@functools.cache
def password_hash() -> str:
    """The stored hash of :data:`PASSWORD`, made once."""
    return generate_password_hash(PASSWORD)


def choose(rng: random.Random, job: dict) -> list[int]:
    """A simulated annotator: the first objects are likelier picks, so majorities of every kind occur."""
    ids = [o["id"] for o in job["objects"] if not o["crowd"]]
    odds = [0.8, 0.5, 0.25] + [0.1] * len(ids)
    return [a for a, p in zip(ids, odds, strict=False) if rng.random() < p]


@dataclasses.dataclass(frozen=True)
class Pace:
    """What every simulated browser of one run shares: the start barrier and when to stop."""

    start: multiprocessing.synchronize.Barrier
    deadline: float  # time.monotonic() after which no new request is made
    max_requests: int  # per client
    think: float  # mean seconds spent looking at a job before answering
    faults: bool  # a fault is planned: retry what the server did not answer, or answered 503
    separate_next: bool = False  # ask /api/next after each submit instead of taking the job from its answer


def annotate_loop(
    port: int, name: str, seed: int, pace: Pace, log: dict
) -> None:
    """Log in, wait for every client, then do jobs until none is left (or the deadline or request budget): the
    first from /api/next, each next one from the answer to the submit before it (as the page does), or, with
    ``pace.separate_next``, from /api/next after each submit."""
    rng = random.Random(seed)
    client = Client(port)
    try:
        client.login(name, PASSWORD)
    finally:
        pace.start.wait()
    body, seconds = _post(client, "/api/next", {}, pace, log, name)
    requests = 1
    log["next"].append(seconds)
    while (job := body["job"]) is not None:
        if time.monotonic() >= pace.deadline or requests >= pace.max_requests:
            return
        if pace.think:  # looking at the image before answering
            time.sleep(rng.uniform(0.5, 1.5) * pace.think)
        chosen = choose(rng, job)
        payload = {
            "task": job["task"]["number"],
            "image_id": job["image"]["id"],
            "selected": chosen,
            "none": not chosen,
            **({} if pace.separate_next else {"next": True}),
        }
        body, seconds = _post(client, "/api/submit", payload, pace, log, name)
        requests += 1
        log["submit"].append(seconds)
        if rng.random() < 0.05:
            # a retry after a lost answer: the same result, the leased job renewed, nothing duplicated; its answer is
            # the one the page goes on with (a job may have come free meanwhile where the first found none)
            again, _ = _post(client, "/api/submit", payload, pace, log, name)
            requests += 1
            if again["result"] != body["result"] or (body.get("job") is not None and _job_key(again) != _job_key(body)):
                raise RuntimeError(f"{name}: resubmission answered {again}")
            body = again
        log["sent"].append((name, payload["task"], payload["image_id"], sorted(chosen)))
        job_seconds = seconds  # from the click to the next job: the submit, and the next asked after it
        if not pace.separate_next and "job" not in body:  # the vote stored, its next lease failed: as the page does
            log["retried"].append("next after a stored vote")
        if pace.separate_next or "job" not in body:
            body, seconds = _post(client, "/api/next", {}, pace, log, name)
            requests += 1
            log["next"].append(seconds)
            job_seconds += seconds
        log["job"].append(job_seconds)
    log["finished"].append(name)


def _job_key(answer: dict) -> tuple[int, int] | None:
    """The (task, image) of the job in an answer, None when it has none."""
    job = answer.get("job")
    return None if job is None else (job["task"]["number"], job["image"]["id"])


def _post(client: Client, path: str, payload: dict, pace: Pace, log: dict, name: str) -> tuple[dict, float]:
    """The JSON answer (HTTP 200) to one API call and its seconds; while a fault is planned, a call the server
    did not answer (connection refused or cut) or answered 503 is sent again (counted in ``log``)."""
    while True:
        try:
            status, body, seconds = client.post_json(path, payload)
        except (OSError, http.client.HTTPException) as exc:
            if not pace.faults or time.monotonic() > pace.deadline:
                raise
            log["retried"].append(type(exc).__name__)
            client.conn.close()
            time.sleep(0.05)
            continue
        if status == 200:
            return body, seconds
        if status == 503 and pace.faults and time.monotonic() < pace.deadline:
            log["retried"].append("503")
            time.sleep(0.05)
            continue
        raise RuntimeError(f"{name}: {path} answered HTTP {status}: {body}")


def floor_loop(
    port: int, name: str, seed: int, pace: Pace, log: dict
) -> None:
    """The same client against the floor app: ``max_requests`` back-to-back JSON posts, no login."""
    client = Client(port)
    pace.start.wait()
    for _ in range(pace.max_requests):
        status, body, seconds = client.post_json("/api/next", {})
        if status != 200:
            raise RuntimeError(f"{name}: the floor answered HTTP {status}: {body}")
        log["next"].append(seconds)


def client_process(
    loop: Callable,
    ports: list[int],
    annotators: list[tuple[int, str]],
    pace: Pace,
    results: multiprocessing.Queue,
) -> None:
    """One process of simulated browsers, a thread each, annotator n on ``ports[n % len(ports)]``.

    ``loop``: :func:`annotate_loop` or :func:`floor_loop`. Puts its log (latencies, what was sent) on ``results``.
    """
    log: dict[str, list] = {"next": [], "submit": [], "job": [], "sent": [], "finished": [], "errors": [],
                            "retried": []}

    def guarded(seed: int, name: str) -> None:
        try:
            loop(ports[seed % len(ports)], name, seed, pace, log)
        except BaseException as exc:  # reported by the parent
            log["errors"].append(f"{name}: {exc!r}")

    threads = [threading.Thread(target=guarded, args=annotator) for annotator in annotators]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    results.put(log)


def cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` and its children so far (gunicorn's master and workers)."""
    tick = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # the process ended meanwhile
            continue
        if int(stat.parent.name) == pid or int(fields[1]) == pid:
            total += (int(fields[11]) + int(fields[12])) / tick
    return total


def server_times(workdir: Path) -> dict[str, np.ndarray]:
    """Milliseconds the servers spent per request (gunicorn's %(D)s), per API endpoint."""
    times: dict[str, list[float]] = collections.defaultdict(list)
    for line in _access_lines(workdir):
        method, path, _status, micros = line.split()
        if method == "POST" and path in ("/api/next", "/api/submit"):
            times[path.rsplit("/", 1)[1]].append(int(micros) / 1000)
    return {endpoint: np.array(values) for endpoint, values in times.items()}


def independent_majority(sent: list, instances: dict, min_votes: int) -> dict[tuple[int, int], int]:
    """{(task, ann_id): 0|1} from the clients' own records and the instances file alone."""
    yes: dict[tuple[int, int], int] = collections.defaultdict(int)
    for _name, task, _image, chosen in sent:
        for ann in chosen:
            yes[(task, ann)] += 1
    tasks = {task for _, task, _, _ in sent}
    return {(t, a["id"]): int(yes[(t, a["id"])] >= min_votes) for t in tasks for a in instances["annotations"]}


def independent_dawid_skene(sent: list, instances: dict) -> dict[tuple[int, int], int]:
    """{(task, ann_id): 0|1}: the stop rule's model (``fit_model``) fitted on the clients' own records, each
    ballot expanded over its image's selectable objects as read from the instances file."""
    objects: dict[int, list[int]] = collections.defaultdict(list)
    for ann in sorted(instances["annotations"], key=lambda a: a["id"]):
        if not ann["iscrowd"]:
            objects[ann["image_id"]].append(ann["id"])
    table = expand_ballots([t for _, t, _, _ in sent], [i for _, _, i, _ in sent], [n for n, _, _, _ in sent],
                           [c for _, _, _, c in sent], objects)
    labels, _ = posterior(table, fit_model(table))
    return {(t, a): int(v) for (t, _i, a), v in zip(table.keys.tolist(), labels.tolist(), strict=True)}


def run_backend(name: str, db_url: str, world: Path, workdir: Path, shape: tuple[int, int], args,
                fault: Callable[[ServerSet], str] | None = None) -> dict:
    """The floor, then the campaign on a fresh database, both under gunicorn ``shape`` (workers, threads);
    ``fault``: done to the servers (or their database) ``args.fault_after`` seconds into the campaign, then says
    what it did."""
    store = Campaign.create(db_url, args.annotators_per_item)
    set_redundancy(store.engine, args.annotators_per_item, args.max_annotators_per_item, None, args.stop_confidence)
    import_campaign(store.engine, [world / "instances.json"], world / "lists", world / "images", progress=False)
    names = [f"annotator{n:02d}" for n in range(1, args.annotators + 1)]
    for user in names:
        add_user(store.engine, user, "annotator", None)
    with store.engine.begin() as conn:  # one hash for all: hashing costs ~0.5 s a user on this machine
        conn.execute(text("UPDATE users SET password_hash = :h"), {"h": password_hash()})
    items = _count_items(store)
    k = store.annotators_per_item
    done_to: list[str] = []
    with ServerSet(db_url, workdir / "campaign", shape, args.servers) as running:
        timer = threading.Timer(args.fault_after, lambda: done_to.append(fault(running))) if fault else None
        logs, wall, cpu = run_clients(annotate_loop, running.ports, names, 4 * items + 10, args, running.pids,
                                      timer)
    keys = ("next", "submit", "job", "sent", "finished", "errors", "retried")
    log = {key: [v for part in logs for v in part[key]] for key in keys}
    if log["errors"]:
        raise RuntimeError(f"{name}: {len(log['errors'])} client errors, first: {log['errors'][0]}")
    if fault and not done_to:
        raise RuntimeError(f"{name}: the campaign ended before the fault (--fault-after {args.fault_after})")
    finished = len(log["finished"]) == len(names)
    most = args.max_annotators_per_item if args.stop_confidence else k
    check_invariants(store, log["sent"], k, items, finished, most)
    check_export(store, log["sent"], world, workdir, items, name, args.stop_confidence > 0)
    store_complete = sum(done >= k for done, _ in audit_campaign(store.engine).votes_per_item)
    states = campaign_report(store)["states"]
    store.close()
    requests = sum(line.startswith("POST /api/") for line in _access_lines(workdir / "campaign"))
    floor, floor_cpu = run_floor(workdir / "floor", shape, names, requests, args)
    ms = {endpoint: np.array(log[endpoint]) * 1000 for endpoint in ("next", "submit", "job")}
    served = server_times(workdir / "campaign")
    return {
        "backend": name if args.servers == 1 else f"{name}×{args.servers}",
        "shape": shape,
        "items": items,
        "submits": len(log["sent"]),
        "wall_s": wall,
        "submits_per_s": len(log["sent"]) / wall,
        "requests_per_s": requests / wall,
        "floor_per_s": floor,
        "floor_cpu_ms_per_request": floor_cpu,
        "cpu_ms_per_request": 1000 * cpu / requests,
        "cpu_ms_per_job": 1000 * cpu / len(log["sent"]),
        "cycle_s": wall * args.annotators / len(log["sent"]),
        "finished_clients": len(log["finished"]),
        "finished": finished,
        "complete_items": store_complete,
        "states": states,
        "fault": done_to[0] if done_to else None,
        "retried": collections.Counter(log["retried"]),
        **{f"{e}_p50_ms": float(np.percentile(v, 50)) for e, v in ms.items()},
        **{f"{e}_p95_ms": float(np.percentile(v, 95)) for e, v in ms.items()},
        **{f"{e}_server_p95_ms": float(np.percentile(v, 95)) for e, v in served.items()},
        **{f"{e}_server_p50_ms": float(np.percentile(v, 50)) for e, v in served.items()},
        "server": f"{args.servers} × gunicorn {shape[0]} workers × {shape[1]} threads",
        "one_request": not args.separate_next,
    }


def check_export(store: Campaign, sent: list, world: Path, workdir: Path, items: int, name: str,
                 stop_rule: bool = False) -> None:
    """The export equals a majority (with the stop rule: Dawid–Skene) computed here from the clients' own records."""
    out = workdir / "export"
    export_campaign(store, out, aggregate="dawid-skene" if stop_rule else "majority")
    instances = json.loads((world / "instances.json").read_text())
    expected = independent_dawid_skene(sent, instances) if stop_rule else independent_majority(sent, instances, 3)
    exported = {}
    for path in out.glob("task_*_*.json"):
        task = int(path.name.split("_")[1])
        for ann in read_task_file(path)["annotations"]:
            exported[(task, ann["id"])] = ann["category_id"]
    # an object of a task nobody voted on yet (a campaign stopped early) is not preferred
    if len(exported) != 5 * items or any(v != expected.get(key, 0) for key, v in exported.items()):
        raise RuntimeError(f"{name}: the export differs from the independent "
                           + ("Dawid–Skene" if stop_rule else "majority"))


class ServerSet:
    """``count`` gunicorn instances of the app (or of the floor app) on distinct ports, each with its own secret
    key, its folder ``workdir/server<n>``; one of them can be killed and started again on its port."""

    def __init__(self, db_url: str, workdir: Path, shape: tuple[int, int], count: int, floor: bool = False) -> None:
        self.db_url, self.workdir, self.shape = db_url, workdir, shape
        self.app = {"app": "floor_app:app", "pythonpath": Path(__file__).parent} if floor else {}
        self.secrets = [os.urandom(16).hex() for _ in range(count)]
        self.stacks = [contextlib.ExitStack() for _ in range(count)]
        self.running: list = [None] * count

    def _start(self, n: int, port: int | None = None) -> None:
        folder = self.workdir / f"server{n + 1}"
        folder.mkdir(parents=True, exist_ok=True)
        self.running[n] = self.stacks[n].enter_context(
            gunicorn(self.db_url, folder, *self.shape, port=port, secret=self.secrets[n], **self.app))

    def __enter__(self) -> ServerSet:
        try:
            for n in range(len(self.running)):
                self._start(n)
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *_exc) -> None:
        for stack in self.stacks:
            stack.close()

    @property
    def ports(self) -> list[int]:
        """The servers' loopback ports."""
        return [server.port for server in self.running]

    @property
    def pids(self) -> list[int]:
        """The servers' master processes."""
        return [server.process.pid for server in self.running]

    def kill_and_restart(self, n: int = 0) -> str:
        """``kill -9`` server ``n``'s master and workers at once, then start it again on its port; what happened."""
        began = time.monotonic()
        master = self.running[n].process
        workers = _children(master.pid)
        for pid in [master.pid, *workers]:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        master.wait()
        port = self.running[n].port
        while _listening(port):  # the killed workers held the listening socket too
            time.sleep(0.05)
        self.stacks[n].close()
        self.stacks[n] = contextlib.ExitStack()
        self._start(n, port)
        return (f"kill -9 of server {n + 1} (its master and {len(workers)} workers), serving again after "
                f"{time.monotonic() - began:.1f} s")


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid``."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            if int(stat.read_text().rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(stat.parent.name))
        except (OSError, ValueError):
            continue
    return found


def _listening(port: int) -> bool:
    """Whether something still accepts connections on loopback ``port``."""
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def run_floor(workdir: Path, shape: tuple[int, int], names: list[str], requests: int, args) -> tuple[float, float]:
    """Requests per second of the floor app under the same gunicorn shape and clients, ``requests`` in all,
    and its server CPU milliseconds per request."""
    with ServerSet("unused://", workdir, shape, args.servers, floor=True) as running:
        logs, wall, cpu = run_clients(floor_loop, running.ports, names, -(-requests // len(names)), args, running.pids)
    errors = [e for part in logs for e in part["errors"]]
    if errors:
        raise RuntimeError(f"floor: {len(errors)} client errors, first: {errors[0]}")
    answered = sum(len(part["next"]) for part in logs)
    return answered / wall, 1000 * cpu / answered


def _access_lines(workdir: Path) -> list[str]:
    return [line for log in sorted(workdir.glob("server*/access.log")) for line in log.read_text().splitlines()]


def run_clients(
    loop: Callable, ports: list[int], names: list[str], max_requests: int, args, pids: Sequence[int] = (),
    fault: threading.Timer | None = None,
) -> tuple[list[dict], float, float]:
    """Simulated browsers running ``loop`` against the servers on ``ports``: their logs, the wall time and the
    CPU seconds of the server processes ``pids``, both from the moment every browser has logged in (NaN when a
    ``fault``, started at that moment, replaced a server)."""
    deadline = time.monotonic() + args.time_limit  # the login phase counts against the limit too
    # the simulated browsers run in several processes, so that client-side Python does not queue
    # every response behind one interpreter lock
    context = multiprocessing.get_context("spawn")
    barrier = context.Barrier(len(names) + 1)
    results = context.Queue()
    groups = [list(enumerate(names))[g :: args.client_processes] for g in range(args.client_processes)]
    pace = Pace(barrier, deadline, max_requests, args.think_ms / 1000, fault is not None, args.separate_next)
    clients = [
        context.Process(target=client_process, args=(loop, ports, group, pace, results)) for group in groups if group
    ]
    for c in clients:
        c.start()
    try:
        barrier.wait(timeout=args.time_limit)  # logins (password hashing) are not part of the timed campaign
        began, cpu_began = time.perf_counter(), sum(cpu_seconds(pid) for pid in pids)
        if fault is not None:
            fault.start()
        logs = [results.get(timeout=max(1.0, deadline - time.monotonic() + 30)) for _ in clients]
        cpu = float("nan") if fault is not None else sum(cpu_seconds(pid) for pid in pids) - cpu_began
        return logs, time.perf_counter() - began, cpu
    finally:
        if fault is not None:
            fault.join()
        for c in clients:
            c.join(timeout=30)


def _count_items(store: Campaign) -> int:
    with store.engine.connect() as conn:
        return conn.execute(text("SELECT COUNT(*) FROM items")).scalar_one()


def check_invariants(store: Campaign, sent: list, k: int, items: int, finished: bool = True, most: int | None = None
                     ) -> None:
    """Exactly K votes per item, no lease left, no open item (stored count and a recount), and the database
    equals what the clients sent. A campaign stopped before its end (not ``finished``): at most K votes per
    item, its count equal to its stored votes, the stored count of open items equal to a recount.
    With the stop rule (``most`` = M > K): between K and M votes per item instead of exactly K, and open items
    allowed (a refit after the last job may reopen some) as long as the stored count equals a recount."""
    audit = audit_campaign(store.engine)
    per_item = audit.votes_per_item
    most = k if most is None else most
    if len(per_item) != items:
        raise RuntimeError(f"{len(per_item)} items stored, {items} imported")
    if finished and any(not k <= done <= most or n != done for done, n in per_item):
        raise RuntimeError(f"not every item has {k} to {most} votes: {sorted(set(per_item))}")
    if not finished and any(done > most or n != done for done, n in per_item):
        raise RuntimeError(f"an item has more than {most} votes or a count unlike its votes: {sorted(set(per_item))}")
    if finished and audit.leases:
        raise RuntimeError(f"{audit.leases} leases left over")
    closed = most == k  # with the stop rule a refit may reopen items after the last job
    if audit.open_items[0] != audit.open_items[1] or (finished and closed and audit.open_items != (0, 0)):
        raise RuntimeError(f"open items (stored, counted) at the end: {audit.open_items}")
    if audit.choices != sorted(sent):
        raise RuntimeError("the stored submissions differ from what the clients sent")


def parse_shapes(value: str) -> list[tuple[int, int]]:
    """``"1x8,2x8"`` → [(1, 8), (2, 8)]: gunicorn workers × threads."""
    try:
        shapes = [tuple(int(n) for n in part.lower().split("x")) for part in value.split(",")]
    except ValueError:
        shapes = []
    if not shapes or any(len(s) != 2 or min(s) < 1 for s in shapes):
        raise argparse.ArgumentTypeError(f"expected WORKERSxTHREADS[,...], e.g. 1x8,2x8; got {value!r}")
    return shapes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--annotators", type=int, default=32)
    parser.add_argument("--images", type=int, default=60)
    parser.add_argument("--tasks", type=int, default=4, help="tasks per image (items = images × tasks)")
    parser.add_argument("--time-limit", type=float, default=180.0, help="seconds per campaign")
    parser.add_argument("--backends", default="sqlite,postgres")
    parser.add_argument(
        "--think-ms",
        type=float,
        default=0.0,
        help="mean pause before each answer (0: back-to-back requests, the saturation test)",
    )
    parser.add_argument(
        "--configs",
        type=parse_shapes,
        default=parse_shapes(",".join(f"{w}x{t}" for w, t in SWEEP)),
        help="gunicorn shapes WORKERSxTHREADS to sweep, each with its own floor",
    )
    parser.add_argument("--servers", type=int, default=1, help="gunicorn instances against the one database")
    parser.add_argument("--client-processes", type=int, default=4, help="processes the simulated browsers run in")
    parser.add_argument("--fault", choices=("none", "kill", "pg-restart"), default="none",
                        help="kill -9 the first server, or restart PostgreSQL, --fault-after s into each campaign")
    parser.add_argument("--fault-after", type=float, default=3.0, help="seconds into the campaign of the fault")
    parser.add_argument("--annotators-per-item", type=int, default=5, help="K")
    parser.add_argument("--max-annotators-per-item", type=int, default=None, help="M, with --stop-confidence")
    parser.add_argument("--stop-confidence", type=float, default=0.0,
                        help="C: stop when confident on (0: off, every item exactly K votes)")
    parser.add_argument("--separate-next", action="store_true",
                        help="ask /api/next after each submit (two requests a job) instead of the submit's own answer")
    parser.add_argument("--rounds", type=int, default=1,
                        help="campaigns per backend and shape, one after the other (the p95s' median is reported)")
    args = parser.parse_args()
    if args.max_annotators_per_item is None:
        args.max_annotators_per_item = args.annotators_per_item
    if args.servers < 1:
        parser.error("--servers must be at least 1")
    if args.rounds < 1:
        parser.error("--rounds must be at least 1")
    if args.fault == "pg-restart" and args.backends != "postgres":
        parser.error("--fault pg-restart needs --backends postgres")
    unknown = sorted(set(args.backends.split(",")) - {"sqlite", "postgres"})
    if unknown:
        parser.error(f"unknown backend {unknown[0]!r} (choose from sqlite, postgres)")
    load = os.getloadavg()[0]
    results = []
    with tempfile.TemporaryDirectory(prefix="bench-annotate-") as tmp:
        root = Path(tmp)
        make_world(root / "world", images=args.images, tasks=tuple(range(1, args.tasks + 1)))
        for backend in args.backends.split(","):
            if backend == "postgres" and not postgres_available():
                print("postgres: skipped (no server binaries and no COCOTASKS_TEST_PG_URL)")
                continue
            with contextlib.ExitStack() as stack:
                server_url = stack.enter_context(postgres_server()) if backend == "postgres" else None
                runs = [(n, shape) for n in range(1, args.rounds + 1) for shape in args.configs]
                for n, (workers, threads) in tqdm(runs, desc=backend, unit="campaign"):
                    workdir = root / f"{backend}-{workers}x{threads}-{n}"
                    workdir.mkdir()
                    url = fresh_database(server_url) if server_url else str(workdir / "campaign.db")
                    fault = {"none": None, "kill": ServerSet.kill_and_restart,
                             "pg-restart": functools.partial(_restart_database, server_url)}[args.fault]
                    results.append(run_backend(backend, url, root / "world", workdir, (workers, threads), args,
                                               fault))
    report(results, args, load)


def _restart_database(server_url: str, _servers: ServerSet) -> str:
    began = time.monotonic()
    restart_postgres(server_url)
    return f"PostgreSQL restarted (fast shutdown), accepting connections again after {time.monotonic() - began:.1f} s"


def report(results: list[dict], args: argparse.Namespace, load: float) -> None:
    """Print the latency table (each backend under serve's default shape), the sweep and the summary lines."""
    pace = f"think time ≈{args.think_ms:.0f} ms per job" if args.think_ms else "no think time (saturation)"
    k, most = args.annotators_per_item, args.max_annotators_per_item
    rule = (f"K={k}, stop when confident at {args.stop_confidence:g} up to M={most}" if args.stop_confidence
            else f"K={k}")
    target = PACED_TARGET_P95_MS if args.think_ms else TARGET_P95_MS
    print(f"\n{args.annotators} concurrent annotators, loopback, {rule}, {pace}; target p95 ≤ {target:.0f} ms")
    print(f"load average at the start: {load:.1f} on {os.cpu_count()} cores")
    if args.separate_next:
        print("two requests a job: /api/next after each submit")
    else:
        print("one request a job: each submit's answer brings the next job (leased in the same transaction); next "
              "is each annotator's first job only")
    print("latency as the clients see it (queueing included) | time spent in the server (gunicorn %(D)s)")
    print(
        f"{'backend':<9} {'items':>5} {'submits':>7} {'next p50/p95':>13} {'submit p50/p95':>15} "
        f"{'| server next':>14} {'server submit':>14} {'submits/s':>9}  target  server"
    )
    defaults = [r for r in results if r["shape"] == default_shape(r["backend"])] or results
    for r in defaults:
        met = met_target(r, target)
        print(
            f"{r['backend']:<9} {r['items']:>5} {r['submits']:>7} "
            f"{r['next_p50_ms']:>6.1f}/{r['next_p95_ms']:<6.1f} {r['submit_p50_ms']:>7.1f}/{r['submit_p95_ms']:<7.1f} "
            f"| {r['next_server_p50_ms']:>5.1f}/{r['next_server_p95_ms']:<6.1f} "
            f"{r['submit_server_p50_ms']:>6.1f}/{r['submit_server_p95_ms']:<6.1f} {r['submits_per_s']:>9.1f}  "
            f"{'met' if met else 'MISSED':<6}  {r['server']}"
        )
    for r in defaults:
        print(f"{r['backend']}: from a submit to the next job (what the page waits for after a click) p50/p95 "
              f"{r['job_p50_ms']:.1f}/{r['job_p95_ms']:.1f} ms")
    if args.rounds > 1:
        print_rounds(results, target)
    print("\nsweep: the annotation server's API requests/s beside the floor's (trivial Flask endpoint, same gunicorn,")
    print("same clients, as many requests); goal: at least half the floor")
    print(
        f"{'backend':<11} {'shape':>6} {'floor req/s':>11} {'app req/s':>9} {'of floor':>8} "
        f"{'next p95':>8} {'submit p95':>10} {'CPU ms/job':>10} {'CPU ms/request app, floor':>26}"
    )
    for r in results:
        print(
            f"{r['backend']:<11} {r['shape'][0]:>2}x{r['shape'][1]:<3} {r['floor_per_s']:>11.1f} "
            f"{r['requests_per_s']:>9.1f} {ratio(r, args):>8} "
            f"{r['next_p95_ms']:>8.1f} {r['submit_p95_ms']:>10.1f} {r['cpu_ms_per_job']:>10.1f} "
            f"{r['cpu_ms_per_request']:>18.2f}, {r['floor_cpu_ms_per_request']:.2f}"
        )
    for r in defaults:
        print(
            f"{r['backend']} {r['shape'][0]}x{r['shape'][1]}: {ratio(r, args)} the "
            f"floor's throughput; {r['cpu_ms_per_job']:.1f} ms server CPU per job, so one core serves "
            f"{1000 * r['cycle_s'] / r['cpu_ms_per_job']:.0f} annotators at this run's pace "
            f"(a job every {r['cycle_s']:.2f} s each)"
        )
    for r in results:
        if r["retried"]["next after a stored vote"]:
            print(f"{r['backend']} {r['shape'][0]}x{r['shape'][1]}: {r['retried']['next after a stored vote']} votes "
                  "stored whose next lease failed (the database unavailable): the job asked for by /api/next")
        if r["fault"]:
            retried = ", ".join(f"{n} {why}" for why, n in r["retried"].most_common()) or "none"
            print(f"{r['backend']} {r['shape'][0]}x{r['shape'][1]}: {r['fault']} ({args.fault_after:g} s in); "
                  f"requests sent again: {retried}; no answer other than 200 and 503")
        if not r["finished"]:
            print(f"{r['backend']} {r['shape'][0]}x{r['shape'][1]}: stopped at the time limit with "
                  f"{r['complete_items']} of {r['items']} items complete; checked as far as it went: at most "
                  f"{most} votes per item, each item's count = its stored votes, stored open-item count = a recount")
    for r in results:
        if r["states"]:
            s = r["states"]
            print(f"{r['backend']} {r['shape'][0]}x{r['shape'][1]}: {r['submits'] / r['items']:.2f} votes per item; "
                  f"{s['settled']} items settled, {s['open']} open, {s['at the cap']} at the cap under the model "
                  f"fitted on {s['model_votes']} votes")
    votes = f"{k} to {most} votes" if args.stop_confidence else f"exactly {k} votes"
    export = "the Dawid–Skene export == the rule's model fitted here" if args.stop_confidence else (
        "export == independent majority")
    print(f"invariants: every item {votes} (a campaign stopped early: see above), stored == sent, {export}: OK")


def met_target(result: dict, target: float) -> bool:
    """Whether the p95s of a campaign are within ``target``: submit's, and next's when each job is asked for by a
    next of its own (one request a job: next is only the first job, all annotators at once after the start)."""
    return result["submit_p95_ms"] <= target and (result["one_request"] or result["next_p95_ms"] <= target)


def print_rounds(results: list[dict], target: float) -> None:
    """Per backend and shape, the median (and range) of its rounds' p95s, and in how many rounds both met the
    target."""
    runs: dict[str, list[dict]] = {}
    for r in results:
        runs.setdefault(f"{r['backend']} {r['shape'][0]}x{r['shape'][1]}", []).append(r)
    for name, rounds in runs.items():
        met = sum(met_target(r, target) for r in rounds)
        spans = []
        for key, label in (("next_p95_ms", "next"), ("submit_p95_ms", "submit"),
                           ("next_server_p95_ms", "server next"), ("submit_server_p95_ms", "server submit"),
                           ("job_p95_ms", "submit to next job")):
            values = [r[key] for r in rounds]
            spans.append(f"{label} {np.median(values):.1f} ({min(values):.1f}-{max(values):.1f})")
        print(f"{name}, {len(rounds)} rounds, p95 median (range): {', '.join(spans)}; target met in {met} of "
              f"{len(rounds)}")


def ratio(result: dict, args: argparse.Namespace) -> str:
    """The campaign's requests per second over the floor's; none with think time (the floor is back to back)."""
    return "n/a (paced)" if args.think_ms else f"{result['requests_per_s'] / result['floor_per_s']:.2f}x"


def default_shape(backend: str) -> tuple[int, int]:
    """The workers × threads ``cocotasks annotate serve`` picks for this backend on this machine."""
    return serve_shape("sqlite:///x" if backend == "sqlite" else "postgresql://x")


if __name__ == "__main__":
    main()
