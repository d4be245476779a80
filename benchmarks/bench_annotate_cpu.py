"""CPU time of the annotation app per API request, in process: /api/next and /api/submit, one at a time.

The campaign of ``bench_annotate.py`` (32 annotators, 60 images × 4 tasks, K=5) is done to the end by
calling the WSGI app directly, each request's environ built beforehand, so that what is timed is the
app alone (Flask, session and CSRF checks, SQL, JSON), without gunicorn, HTTP or other processes.
``time.process_time`` depends far less on the machine's load than requests per second; run it from two
checkouts one after the other (A/B, several rounds) to compare versions. SQLite's own work counts (it
runs in this process), PostgreSQL's does not.

    python benchmarks/bench_annotate_cpu.py [--backend sqlite|postgres] [--images 60] [--tasks 4] [--jobs N]
                                            [--profile out.prof] [--breakdown] [--one-request]

``--jobs N`` stops after N jobs (e.g. ``--images 3600 --tasks 14 --jobs 2000``: the first jobs of a
50,400-item campaign, to set beside the same count on the small one).

``--one-request`` has each submit ask for the next job in its answer, as the annotation page does (one request a
job); either way the CPU per job is printed beside the CPU per request.

``--breakdown`` prints where each request's CPU time goes, by layer: Flask's session cookie, Flask-WTF's CSRF
check, connection checkout and return, SQL through SQLAlchemy and, of it, the time inside the driver (SQLite's own
work); the rest is Flask, werkzeug and this package's own code. Each layer's functions, and the whole request, are
timed by a wrapper (``time.perf_counter``; one request at a time, so on a quiet machine that is CPU time), not by
a profiler, so the shares are close to those of the unprofiled run.

``--stop-confidence C`` (with ``--annotators-per-item K --max-annotators-per-item M``) measures the stop rule's
cost in one run: ``--rounds`` times, a campaign of fixed K and one with the rule on (K to M, settled at C; its
refit thread runs in this process, so its CPU time is counted too), one after the other; printed, each one's
CPU per request and the ratio of /api/submit's (goal: at most 1.25).
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import functools
import importlib
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

import orjson
from sqlalchemy import text
from werkzeug.test import EnvironBuilder

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_annotate import PASSWORD, choose, password_hash  # noqa: E402

from cocotasks.annotate.accounts import add_user  # noqa: E402
from cocotasks.annotate.app import create_app  # noqa: E402
from cocotasks.annotate.campaign import Campaign  # noqa: E402
from cocotasks.annotate.importer import import_campaign  # noqa: E402
from cocotasks.annotate.submissions import set_redundancy  # noqa: E402
from tests.annotate.conftest import Browser  # noqa: E402
from tests.annotate.pg import fresh_database, postgres_server  # noqa: E402
from tests.annotate.world import make_world  # noqa: E402


def logged_in(app, names: list[str]) -> list[dict[str, str]]:
    """The headers each annotator's page sends with an API call (session cookie, CSRF token), after logging in."""
    headers = []
    for name in names:
        browser = Browser(app.test_client())
        if browser.login(name, PASSWORD).status_code != 302:
            raise RuntimeError(f"{name} could not log in")
        cookie = "; ".join(f"{c.key}={c.value}" for c in browser.client._cookies.values())
        headers.append({"X-CSRFToken": browser.token, "Cookie": cookie, "Host": "localhost"})
    return headers


def campaign(app, headers: list[dict[str, str]], jobs: int | None = None, one_request: bool = False
             ) -> dict[str, list[float]]:
    """Every annotator in turn: next job, then submit, until none is left (or ``jobs`` were done); the CPU seconds
    of each request (the process's, other threads' included; as ``"submit thread"``, the request's own thread's
    for each submit; as ``"next wall"``, each next's wall-clock seconds, PostgreSQL's work included).
    ``one_request``: as the page does, each submit asks for the next job in its answer (next: the first jobs)."""
    rng = random.Random(1)
    seconds: dict[str, list[float]] = {"next": [], "submit": [], "submit thread": [], "next wall": []}

    def call(endpoint: str, header: dict[str, str], payload: dict) -> dict:
        environ = EnvironBuilder(
            path=f"/api/{endpoint}", method="POST", data=orjson.dumps(payload),
            content_type="application/json", headers=header,
        ).get_environ()  # fmt: skip
        status = []
        began, began_thread, began_wall = time.process_time(), time.thread_time(), time.perf_counter()
        body = b"".join(app(environ, lambda s, _h, _e=None: status.append(s)))
        seconds[endpoint].append(time.process_time() - began)
        if endpoint == "next":
            seconds["next wall"].append(time.perf_counter() - began_wall)
        else:
            seconds["submit thread"].append(time.thread_time() - began_thread)
        if not status[0].startswith("200"):
            raise RuntimeError(f"/api/{endpoint} answered {status[0]}: {body[:200]!r}")
        return orjson.loads(body)

    active = set(range(len(headers)))  # the annotators who may still find a job
    brought: dict[int, dict | None] = {}  # per annotator: the job their last submit's answer brought
    while active and (jobs is None or len(seconds["submit"]) < jobs):
        for n, header in enumerate(headers):
            if n not in active:
                continue
            job = brought.pop(n) if n in brought else call("next", header, {})["job"]
            if job is None:
                active.discard(n)
                continue
            chosen = choose(rng, job)
            payload = {"task": job["task"]["number"], "image_id": job["image"]["id"], "selected": chosen,
                       "none": not chosen}
            answer = call("submit", header, {**payload, "next": True} if one_request else payload)
            if one_request:
                brought[n] = answer["job"]
    return seconds


REQUEST = "whole request"
LAYERS = {  # label: the functions whose time (inclusive, nested calls counted once) is the layer's
    REQUEST: [("flask.app", "Flask", "wsgi_app")],
    "Flask's session cookie": [("flask.sessions", "SecureCookieSessionInterface", "open_session"),
                               ("flask.sessions", "SecureCookieSessionInterface", "save_session")],
    "Flask-WTF's CSRF check": [("flask_wtf.csrf", "CSRFProtect", "protect")],
    "connection checkout and return": [("sqlalchemy.engine.base", "Engine", "connect"),
                                       ("sqlalchemy.engine.base", "Connection", "close")],
    "SQL through SQLAlchemy (BEGIN, statements, COMMIT)": [
        ("sqlalchemy.engine.base", "Connection", "execute"), ("sqlalchemy.engine.base", "Connection", "begin"),
        ("sqlalchemy.engine.base", "Connection", "commit"), ("sqlalchemy.engine.base", "Connection", "rollback")],
    "  of which inside the driver": [("sqlalchemy.engine.default", "DefaultDialect", "do_execute"),
                                     ("sqlalchemy.engine.default", "DefaultDialect", "do_commit")],
}


class Breakdown:
    """Seconds spent in each of :data:`LAYERS`, while installed."""

    def __init__(self) -> None:
        self.seconds = dict.fromkeys(LAYERS, 0.0)
        self._inside: set[str] = set()
        self._saved: list[tuple[type, str, object]] = []

    def __enter__(self) -> Breakdown:
        for label, functions in LAYERS.items():
            for module, cls, name in functions:
                owner = getattr(importlib.import_module(module), cls)
                original = owner.__dict__[name]
                self._saved.append((owner, name, original))
                setattr(owner, name, self._timed(label, original))
        return self

    def __exit__(self, *_exc) -> None:
        for owner, name, original in reversed(self._saved):
            setattr(owner, name, original)

    def _timed(self, label: str, function):
        @functools.wraps(function)
        def timed(*args, **kwargs):
            if label in self._inside:
                return function(*args, **kwargs)
            self._inside.add(label)
            began = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                self.seconds[label] += time.perf_counter() - began
                self._inside.discard(label)

        return timed


def print_breakdown(breakdown: Breakdown, requests: int) -> None:
    total = breakdown.seconds[REQUEST]
    print(f"where the time of a request goes ({1e6 * total / requests:.0f} µs per request, {requests} requests):")
    layers = {label: spent for label, spent in breakdown.seconds.items() if label != REQUEST}
    layers["the rest: Flask, werkzeug, this package"] = (
        total - sum(layers.values()) + layers["  of which inside the driver"])
    for label, spent in layers.items():
        print(f"  {label:<52} {1e6 * spent / requests:6.0f} µs  {100 * spent / total:5.1f} %")


def run(url: str, args: argparse.Namespace, workdir: Path, level: float = 0.0) -> dict[str, list[float]]:
    """Import the world at ``url``, log the annotators in, and time their campaign (profiled with ``--profile``);
    ``level``: the stop rule's C (0: off, K votes per item)."""
    store = Campaign.create(url, args.annotators_per_item)
    if level:
        set_redundancy(store.engine, args.annotators_per_item, args.max_annotators_per_item, None, level)
    world = workdir / "world"
    import_campaign(store.engine, [world / "instances.json"], world / "lists", world / "images", progress=False)
    names = [f"annotator{n:02d}" for n in range(1, args.annotators + 1)]
    for name in names:
        add_user(store.engine, name, "annotator", None)
    with store.engine.begin() as conn:
        conn.execute(text("UPDATE users SET password_hash = :h"), {"h": password_hash()})
    store.close()
    app = create_app({"DATABASE_URL": url, "SECRET_KEY": "bench", "INSTANCE_PATH": str(workdir / "instance")})
    headers = logged_in(app, names)
    profile = cProfile.Profile() if args.profile else None
    breakdown = Breakdown() if args.breakdown else None
    with profile or contextlib.nullcontext(), breakdown or contextlib.nullcontext():
        seconds = campaign(app, headers, args.jobs, args.one_request)
    if profile:
        profile.dump_stats(args.profile)
    if breakdown:
        print_breakdown(breakdown, len(seconds["next"]) + len(seconds["submit"]))
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--backend", choices=("sqlite", "postgres"), default="sqlite")
    parser.add_argument("--annotators", type=int, default=32)
    parser.add_argument("--images", type=int, default=60)
    parser.add_argument("--tasks", type=int, default=4, help="tasks per image (items = images × tasks)")
    parser.add_argument("--jobs", type=int, default=None, help="stop after N jobs (default: all)")
    parser.add_argument("--breakdown", action="store_true", help="print the CPU time per request of each layer")
    parser.add_argument("--profile", help="write a cProfile of the campaign here (the timings then include its cost)")
    parser.add_argument("--annotators-per-item", type=int, default=5, help="K")
    parser.add_argument("--max-annotators-per-item", type=int, default=7, help="M, with --stop-confidence")
    parser.add_argument("--stop-confidence", type=float, default=0.0,
                        help="C: compare a fixed-K campaign with one where stop when confident is on")
    parser.add_argument("--rounds", type=int, default=2, help="with --stop-confidence: A/B rounds")
    parser.add_argument("--one-request", action="store_true",
                        help="each submit asks for the next job in its answer, as the annotation page does")
    args = parser.parse_args()
    levels = [0.0, args.stop_confidence] * args.rounds if args.stop_confidence else [0.0]
    runs = {level: {"next": [], "submit": [], "submit thread": [], "next wall": []} for level in levels}
    with tempfile.TemporaryDirectory(prefix="bench-annotate-cpu-") as tmp, contextlib.ExitStack() as stack:
        workdir = Path(tmp)
        make_world(workdir / "world", images=args.images, tasks=tuple(range(1, args.tasks + 1)))
        server = stack.enter_context(postgres_server()) if args.backend == "postgres" else None
        for n, level in enumerate(levels):
            url = fresh_database(server) if server else str(workdir / f"campaign{n}.db")
            for endpoint, values in run(url, args, workdir, level).items():
                runs[level][endpoint] += values
    items = args.images * args.tasks
    for level, seconds in runs.items():
        rule = (f"stop when confident at {level:g}, K {args.annotators_per_item} to M {args.max_annotators_per_item}"
                if level else f"K {args.annotators_per_item}")
        print(f"{Path(__file__).resolve().parents[1]}, {args.backend}: {len(seconds['submit'])} jobs on {items} "
              f"items ({rule}), CPU per request")
        for endpoint in ("next", "submit"):
            ms = [1000 * v for v in seconds[endpoint]]
            p95 = statistics.quantiles(ms, n=20)[-1]
            print(f"  /api/{endpoint:<7} mean {statistics.fmean(ms):.3f} ms, median {statistics.median(ms):.3f} ms, "
                  f"p95 {p95:.3f} ms")
        wall = [1000 * v for v in seconds["next wall"]]
        print(f"  /api/next wall-clock: median {statistics.median(wall):.3f} ms, "
              f"p95 {statistics.quantiles(wall, n=20)[-1]:.3f} ms (goal at 50,400 items: p95 ≤ 10 ms)")
        print(f"  /api/submit in its own thread: mean {1000 * statistics.fmean(seconds['submit thread']):.3f} ms")
        everything = seconds["next"] + seconds["submit"]
        print(f"  both     mean {1000 * statistics.fmean(everything):.3f} ms over {len(everything)} requests")
        way = "one request a job, the submit's answer bringing the next" if args.one_request else "next, then submit"
        print(f"  per job  {1000 * sum(everything) / len(seconds['submit']):.3f} ms ({way})")
    if args.stop_confidence:
        ratio = {key: statistics.fmean(runs[args.stop_confidence][key]) / statistics.fmean(runs[0.0][key])
                 for key in ("submit", "submit thread")}
        print(f"/api/submit CPU with the stop rule on / off: {ratio['submit']:.2f} (goal ≤ 1.25; {args.rounds} rounds, "
              f"interleaved; the process's CPU, refits included), {ratio['submit thread']:.2f} in the request's thread")


if __name__ == "__main__":
    main()
