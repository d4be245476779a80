"""CPU time of the annotation app per API request, in process: /api/next and /api/submit, one at a time.

The campaign of ``bench_annotate.py`` (32 annotators, 60 images × 4 tasks, K=5) is done to the end by
calling the WSGI app directly, each request's environ built beforehand, so that what is timed is the
app alone (Flask, session and CSRF checks, SQL, JSON), without gunicorn, HTTP or other processes.
``time.process_time`` depends far less on the machine's load than requests per second; run it from two
checkouts one after the other (A/B, several rounds) to compare versions. SQLite's own work counts (it
runs in this process), PostgreSQL's does not.

    python benchmarks/bench_annotate_cpu.py [--backend sqlite|postgres] [--images 60] [--tasks 4] [--jobs N]
                                            [--profile out.prof]

``--jobs N`` stops after N jobs (e.g. ``--images 3600 --tasks 14 --jobs 2000``: the first jobs of a
50,400-item campaign, to set beside the same count on the small one).

``--stop-confidence C`` (with ``--annotators-per-item K --max-annotators-per-item M``) measures the stop rule's
cost in one run: ``--rounds`` times, a campaign of fixed K and one with the rule on (K to M, settled at C; its
refit thread runs in this process, so its CPU time is counted too), one after the other; printed, each one's
CPU per request and the ratio of /api/submit's (goal: at most 1.25).
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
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


def campaign(app, headers: list[dict[str, str]], jobs: int | None = None) -> dict[str, list[float]]:
    """Every annotator in turn: next job, then submit, until none is left (or ``jobs`` were done); the CPU seconds
    of each request (the process's, other threads' included; and, as ``"submit thread"``, the request's own thread's
    for each submit)."""
    rng = random.Random(1)
    seconds: dict[str, list[float]] = {"next": [], "submit": [], "submit thread": []}

    def call(endpoint: str, header: dict[str, str], payload: dict) -> dict:
        environ = EnvironBuilder(
            path=f"/api/{endpoint}", method="POST", data=orjson.dumps(payload),
            content_type="application/json", headers=header,
        ).get_environ()  # fmt: skip
        status = []
        began, began_thread = time.process_time(), time.thread_time()
        body = b"".join(app(environ, lambda s, _h, _e=None: status.append(s)))
        seconds[endpoint].append(time.process_time() - began)
        if endpoint == "submit":
            seconds["submit thread"].append(time.thread_time() - began_thread)
        if not status[0].startswith("200"):
            raise RuntimeError(f"/api/{endpoint} answered {status[0]}: {body[:200]!r}")
        return orjson.loads(body)

    active = list(headers)
    while active and (jobs is None or len(seconds["submit"]) < jobs):
        for header in list(active):
            job = call("next", header, {})["job"]
            if job is None:
                active.remove(header)
                continue
            chosen = choose(rng, job)
            payload = {"task": job["task"]["number"], "image_id": job["image"]["id"], "selected": chosen}
            call("submit", header, {**payload, "none": not chosen})
    return seconds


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
    with profile or contextlib.nullcontext():
        seconds = campaign(app, headers, args.jobs)
    if profile:
        profile.dump_stats(args.profile)
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--backend", choices=("sqlite", "postgres"), default="sqlite")
    parser.add_argument("--annotators", type=int, default=32)
    parser.add_argument("--images", type=int, default=60)
    parser.add_argument("--tasks", type=int, default=4, help="tasks per image (items = images × tasks)")
    parser.add_argument("--jobs", type=int, default=None, help="stop after N jobs (default: all)")
    parser.add_argument("--profile", help="write a cProfile of the campaign here (the timings then include its cost)")
    parser.add_argument("--annotators-per-item", type=int, default=5, help="K")
    parser.add_argument("--max-annotators-per-item", type=int, default=7, help="M, with --stop-confidence")
    parser.add_argument("--stop-confidence", type=float, default=0.0,
                        help="C: compare a fixed-K campaign with one where stop when confident is on")
    parser.add_argument("--rounds", type=int, default=2, help="with --stop-confidence: A/B rounds")
    args = parser.parse_args()
    levels = [0.0, args.stop_confidence] * args.rounds if args.stop_confidence else [0.0]
    runs = {level: {"next": [], "submit": [], "submit thread": []} for level in levels}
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
            print(f"  /api/{endpoint:<7} mean {statistics.fmean(ms):.3f} ms, median {statistics.median(ms):.3f} ms")
        print(f"  /api/submit in its own thread: mean {1000 * statistics.fmean(seconds['submit thread']):.3f} ms")
        everything = seconds["next"] + seconds["submit"]
        print(f"  both     mean {1000 * statistics.fmean(everything):.3f} ms over {len(everything)} requests")
    if args.stop_confidence:
        ratio = {key: statistics.fmean(runs[args.stop_confidence][key]) / statistics.fmean(runs[0.0][key])
                 for key in ("submit", "submit thread")}
        print(f"/api/submit CPU with the stop rule on / off: {ratio['submit']:.2f} (goal ≤ 1.25; {args.rounds} rounds, "
              f"interleaved; the process's CPU, refits included), {ratio['submit thread']:.2f} in the request's thread")


if __name__ == "__main__":
    main()
