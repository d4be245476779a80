"""Speed of the annotation page in headless Chromium at 1280×720 on COCO128's real images and masks.

A campaign of task 1 over the COCO128 images with the most objects is served on loopback (werkzeug,
threaded); one annotator logs in. Measured in the page (``performance.now()``, 0 = navigation start):

- first outlines: a reload of ``/`` until the first mask outline is in the DOM, and until it is painted
  (the next animation frame), against the 300 ms target; split into the time until the ``/api/next``
  answer has arrived (server and network) and the page's drawing after it;
- next image: from the ``Enter`` key that submits a choice until the next job's picture has loaded and
  its outlines are drawn, against the 100 ms target.

    python benchmarks/bench_annotate_page.py [--images 12] [--reloads 10]
"""

from __future__ import annotations

import argparse
import json
import logging
import statistics
import sys
import tempfile
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cocotasks.annotate.accounts import add_user  # noqa: E402
from cocotasks.annotate.app import create_app  # noqa: E402
from cocotasks.annotate.campaign import Campaign  # noqa: E402
from cocotasks.annotate.importer import import_campaign  # noqa: E402
from tests.annotate.conftest import CHROMIUM, CHROMIUM_ARGS, serve_in_thread  # noqa: E402

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "coco128"
PASSWORD = "benchmark password"
FIRST_OUTLINES_MS = 300.0
NEXT_IMAGE_MS = 100.0

# Recorded in every page: when the first outline enters the DOM (and is painted), when Enter is
# pressed, and when each picture has loaded.
PROBE = """
window.__bench = {keys: [], images: []};
new MutationObserver((_, observer) => {
  if (!document.querySelector('.shapes polygon')) return;
  window.__bench.outlines = performance.now();
  const answer = performance.getEntriesByType('resource').find((r) => r.name.endsWith('/api/next'));
  window.__bench.answered = answer ? answer.responseEnd : NaN;
  requestAnimationFrame(() => { window.__bench.painted = performance.now(); });
  observer.disconnect();
}).observe(document, {childList: true, subtree: true});
document.addEventListener('keydown', (e) => {
  if (e.key === 'Enter') window.__bench.keys.push(performance.now());
}, true);
document.addEventListener('load', (e) => {
  if (e.target.tagName === 'image') window.__bench.images.push([performance.now(), e.target.getAttribute('href')]);
}, true);
"""


def busiest_images(count: int) -> list[int]:
    """COCO128's images with the most non-crowd objects, most first."""
    data = json.loads((DATA / "annotations" / "instances_train2017.json").read_text())
    objects = Counter(a["image_id"] for a in data["annotations"] if not a["iscrowd"])
    return [image for image, _ in objects.most_common(count)]


def build_campaign(folder: Path, images: list[int]) -> Path:
    """Task 1 over ``images`` in a fresh SQLite campaign with annotator ``bench``."""
    lists = folder / "lists"
    lists.mkdir()
    (lists / "imgIds_task_1_train.txt").write_text("".join(f"{i}\n" for i in images))
    db = folder / "campaign.db"
    store = Campaign.create(str(db))
    import_campaign(store.engine,
        [DATA / "annotations" / "instances_train2017.json"], lists, DATA / "images" / "train2017", progress=False
    )
    add_user(store.engine, "bench", "annotator", PASSWORD)
    store.close()
    return db


def summary(values: list[float]) -> str:
    return f"median {statistics.median(values):6.1f} ms, max {max(values):6.1f} ms over {len(values)}"


def verdict(values: list[float], target: float) -> str:
    return f"target {target:.0f} ms (median): {'met' if statistics.median(values) <= target else 'MISSED'}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--images", type=int, default=12, help="jobs in the campaign (submits measured: one fewer)")
    parser.add_argument("--reloads", type=int, default=10, help="page loads measured for the first outlines")
    args = parser.parse_args()
    if not CHROMIUM.exists():
        sys.exit(f"error: {CHROMIUM} not found (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    logging.getLogger("werkzeug").setLevel(logging.WARNING)  # no line per request
    with tempfile.TemporaryDirectory(prefix="bench-page-") as tmp:
        db = build_campaign(Path(tmp), busiest_images(args.images))
        app = create_app({"DATABASE_URL": str(db), "SECRET_KEY": "bench", "INSTANCE_PATH": tmp})
        with serve_in_thread(app) as url, sync_playwright() as p:
            browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1280, "height": 720})
            page.add_init_script(PROBE)
            page.goto(url + "/login")
            page.fill("input[name=name]", "bench")
            page.fill("input[name=password]", PASSWORD)
            page.click("button[type=submit]")
            page.wait_for_selector(".shapes polygon")
            page.keyboard.press("Escape")  # the policy, shown on the session's first job
            outlines, painted, answered = [], [], []
            for _ in range(args.reloads):
                page.reload()
                page.wait_for_function("() => window.__bench.painted !== undefined")
                bench = page.evaluate("() => window.__bench")
                outlines.append(bench["outlines"])
                painted.append(bench["painted"])
                answered.append(bench["answered"])
            objects = page.locator(".shapes g.object").count()
            page.wait_for_function("() => window.__bench.images.length > 0")
            loaded = []
            for done in range(1, args.images):
                page.locator("#object-list li").first.click()
                page.keyboard.press("Enter")
                page.wait_for_function(
                    "n => window.__bench.images.length > n && document.querySelector('#progress-text')"
                    ".textContent.startsWith(n + ' done')",
                    arg=done,
                )
                bench = page.evaluate("() => window.__bench")
                loaded.append(bench["images"][done][0] - bench["keys"][done - 1])
            browser.close()
    drawing = [o - a for o, a in zip(outlines, answered, strict=True)]
    print(f"COCO128 at 1280x720, {args.images} busiest images (the reloaded job has {objects} objects)")
    print(f"first outlines in the DOM: {summary(outlines)}")
    print(f"  /api/next answered:      {summary(answered)}  (server and network)")
    print(f"  answer to outlines:      {summary(drawing)}  (the page's drawing)")
    print(f"first outlines painted:    {summary(painted)}  {verdict(painted, FIRST_OUTLINES_MS)}")
    print(f"Enter to next image:       {summary(loaded)}  {verdict(loaded, NEXT_IMAGE_MS)}")


if __name__ == "__main__":
    main()
