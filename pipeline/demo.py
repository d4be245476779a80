"""``cocotasks demo``: world → sampling → annotation → dataset → statistics → model and baselines → report.

Every stage calls the same Python API as its own command and meets the next stage at the files of
SPEC §4; the report folder collects their tables and figures as Markdown and HTML.
"""

from __future__ import annotations

import functools
import multiprocessing
import os
import shutil
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import click

from cocotasks.io.errors import CocoTasksError
from cocotasks.text_tables import markdown_table


@dataclass(frozen=True)
class DemoSettings:
    """Sizes of one demo run; ``quick`` trades statistical power for time."""

    images: int
    train_per_task: int
    test_per_task: int
    crop_size: int
    benchmark_rows: tuple[str, ...]
    benchmark_seeds: tuple[int, ...]
    gallery_tasks: tuple[int, ...] | None = None  # the tasks whose galleries are drawn; None: every task


GALLERY_TASKS = (1, 10)  # galleries shown in the report
DEFAULT = DemoSettings(images=1500, train_per_task=300, test_per_task=100, crop_size=112,
                       benchmark_rows=("pick-best-class", "classifier", "joint-classifier", "joint-classifier-class",
                                       "joint-ggnn-class", "weighted-aggregation", "proposed", "proposed-fusion",
                                       "no-visual", "no-visual-box", "ranker", "scene-transformer",
                                       "scene-transformer-fusion"),
                       benchmark_seeds=(0, 1, 2))
QUICK = DemoSettings(images=400, train_per_task=80, test_per_task=30, crop_size=64,
                     benchmark_rows=("pick-best-class", "classifier", "joint-classifier-class", "proposed-fusion"),
                     benchmark_seeds=(0,), gallery_tasks=GALLERY_TASKS)
ANNOTATORS = 5
IMAGES_PER_STEP = 8
EPOCHS = 20
# the paper's 3 epochs over 30,000 images are ~90,000 image updates; a world of ~1,000 training
# images needs more passes. With the authors' class-input initialisation (seed 0, ground-truth boxes,
# (b) / (c) / (f)): 10 epochs 0.707 / 0.687 / 0.708, GGNN not ahead; 20 epochs 0.750 / 0.844 / 0.823
TRAINING = {"images_per_step": IMAGES_PER_STEP, "epochs": EPOCHS}  # every learned row's overrides
# the GGNN whose node states the context stage reads: the proposed model (e), fitted by the benchmark as row
# (e), or as (f), which is the same network (fusion only averages its heads at test)
CONTEXT_ROWS = ("proposed", "proposed-fusion")


@dataclass
class Section:
    """One part of the report: a title, Markdown text and figures (paths relative to the report)."""

    title: str
    text: str
    figures: list[str] = field(default_factory=list)


def _under(name: str) -> property:
    """A read-only property: the path `name` inside the run's output folder."""
    return property(lambda run: run.out / name, doc=f"<out>/{name}")


@dataclass
class DemoRun:
    """Where one demo run writes, and what its stages have reported so far."""

    out: Path
    settings: DemoSettings
    seed: int
    progress: bool
    sections: list[Section] = field(default_factory=list)
    timings: list[tuple[str, float, float]] = field(default_factory=list)  # stage, wall and CPU seconds
    models: dict[tuple[str, int], Path] = field(default_factory=dict)  # the benchmark's saved (row, seed) models

    world = _under("world")
    lists = _under("image_lists")
    dataset = _under("dataset")
    report = _under("report")
    features = _under("features.h5")
    campaign = _under("campaign.db")

    def figure(self, source: Path) -> str:
        """Copy a figure into the report folder; return its path relative to the report."""
        target = self.report / "figures" / f"{source.parent.name}_{source.name}"
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source, target)
        return str(target.relative_to(self.report))


# -- stages ------------------------------------------------------------------------------------------


def stage_world(run: DemoRun) -> None:
    """Generate the synthetic world: images, COCO instances, hidden preferences, detections."""
    from cocotasks.demo.world import generate_world
    from cocotasks.io.jsonio import load_json

    generate_world(run.world, images=run.settings.images, seed=run.seed, progress=run.progress)
    doc = load_json(run.world / "world.json")
    train = load_json(run.world / "instances_train.json")
    test = load_json(run.world / "instances_val.json")
    run.sections.append(Section("Demo world", (
        f"{doc['images']} synthetic images (seed {run.seed}): {len(train['images'])} train with "
        f"{len(train['annotations'])} objects, {len(test['images'])} test with {len(test['annotations'])} objects; "
        f"{len(doc['annotators'])} simulated annotators with error rates "
        f"{', '.join(f'{r:.3f}' for r in doc['annotators'].values())}.\n")))


def stage_sampling(run: DemoRun) -> None:
    """Draw biased per-task image lists from the world's instances, as for COCO (paper §3)."""
    from cocotasks.sampling import read_pool, sample_image_lists

    counts = []
    for split, name, per_task in (("train", "instances_train.json", run.settings.train_per_task),
                                  ("test", "instances_val.json", run.settings.test_per_task)):
        pool = read_pool(run.world / name)
        result = sample_image_lists(pool, split, per_task=min(per_task, pool.size), seed=run.seed, out=run.lists,
                                    progress=False)
        counts.append(f"{split}: {len(result.image_lists)} lists of {min(per_task, pool.size)} images "
                      f"from a pool of {pool.size}")
    run.sections.append(Section("Sampling", "Biased per-task samples (`cocotasks sample`): " + "; ".join(counts)
                                + ". The manifest is `image_lists/sampling_manifest.json`.\n"))


def stage_annotation(run: DemoRun) -> None:
    """A campaign in the annotation database: import, five simulated annotators submit, majority export."""
    from cocotasks.annotate import Campaign, add_annotators, export_campaign, import_campaign, submit_many
    from cocotasks.demo.world_panel import WorldPanel
    from cocotasks.io.image_lists import find_image_list_tasks, read_image_list
    from cocotasks.io.jsonio import load_json

    if run.campaign.exists():
        run.campaign.unlink()
    campaign = Campaign.create(f"sqlite:///{run.campaign}")
    try:
        instances = [run.world / "instances_train.json", run.world / "instances_val.json"]
        import_campaign(campaign.engine, instances, run.lists, run.world / "images", progress=False)
        objects: dict[int, list[int]] = {}
        for path in instances:
            for ann in load_json(path)["annotations"]:
                if not ann["iscrowd"]:
                    objects.setdefault(ann["image_id"], []).append(ann["id"])
        panel = WorldPanel.load(run.world)
        users = add_annotators(campaign.engine, len(panel.names))
        choices: dict[str, list[tuple[int, int, list[int]]]] = {name: [] for name in panel.names}
        for split in ("train", "test"):
            for task in find_image_list_tasks(run.lists, split):
                for image_id in read_image_list(run.lists / f"imgIds_task_{task}_{split}.txt"):
                    votes = panel.votes(task, image_id, objects.get(image_id, []))
                    for name, vote in votes.items():
                        choices[name].append((task, image_id, [a for a, v in vote.items() if v]))
        for user, name in zip(users, panel.names, strict=True):
            submit_many(campaign, user.id, choices[name])
        summary = export_campaign(campaign, run.dataset / "annotations", require_complete=True, votes_dir=run.dataset)
    finally:
        campaign.close()
    run.sections.append(Section("Annotation campaign", (
        f"{summary['items']} (task, image) items imported into the campaign database (`campaign.db`); "
        f"{ANNOTATORS} simulated annotators submitted through the server's submission checks; majority (≥3 of 5) "
        f"exported to `dataset/annotations/` in the released format, raw votes to `dataset/votes_*.json`.\n")))


def stage_quality(run: DemoRun) -> None:
    """Annotator quality of the campaign, and a trial of quality control with unreliable annotators."""
    from cocotasks.annotate.campaign import Campaign
    from cocotasks.annotate.campaign_quality import campaign_quality
    from cocotasks.pipeline.quality_stage import TRIAL, accuracy_plot, quality_markdown, trial_rows
    from cocotasks.quality import FLAG_RULE

    store = Campaign.open(str(run.campaign))
    try:
        table = campaign_quality(store.engine)
    finally:
        store.close()
    rows, curve = trial_rows(run.world, TRIAL)
    figure = run.figure(accuracy_plot(rows, curve, run.out / "quality" / "accuracy_vs_votes.png"))
    trial = markdown_table(["method", "accuracy", "votes per item"],
                           [[r.method, f"{r.accuracy:.4f}", f"{r.votes_per_item:.2f}"] for r in rows])
    run.sections.append(Section("Quality control", (
        f"Per-annotator quality of the campaign (`cocotasks annotate quality`; {FLAG_RULE}; the simulated "
        f"annotators submit all their jobs at once, hence 0 seconds per job):\n\n"
        f"{quality_markdown(table)}\n"
        f"A trial on the same world, whose truth is known: a crowd of {TRIAL.careful} careful annotators and "
        f"{TRIAL.unreliable} unreliable ones (random clickers and contrarians, 2 in 7) votes on every (task, image) "
        f"of the world's lists, each item served in its own random order; {TRIAL.gold_rate:.0%} of the items are "
        f"gold. Accuracy is object by object against the hidden truth (`benchmarks/bench_quality.py`).\n\n"
        f"{trial}\n"), [figure]))


def stage_stats(run: DemoRun) -> None:
    """Table 1, agreement, class priors and figures of the exported dataset."""
    from cocotasks.analysis.report import run_stats

    out = run.out / "stats"
    run_stats(run.dataset / "annotations", out,
              votes=[run.dataset / "votes_train.json", run.dataset / "votes_test.json"], progress=False)
    figures = [run.figure(out / f"{name}.png") for name in ("chosen_by_class", "preferred_per_image",
                                                            "agreement_per_task", "annotator_agreement")
               if (out / f"{name}.png").exists()]
    run.sections.append(Section("Dataset statistics (Table 1)", (out / "table1.md").read_text(), figures))


def stage_features(run: DemoRun) -> None:
    """MobileNetV2 (ImageNet) crop features for every object and for the test split's detections."""
    from cocotasks.io.atomic import write_json_atomic
    from cocotasks.io.detections import detections_to_results, read_detections
    from cocotasks.io.task_files import find_task_files, read_task_file
    from cocotasks.model.features import extract_features
    from cocotasks.weights import DEFAULT_WEIGHTS

    test_images = {img["id"] for path in find_task_files(run.dataset / "annotations", "test").values()
                   for img in read_task_file(path)["images"]}
    detections = read_detections(run.world / "detections_test.json")
    detections = detections[detections["image_id"].isin(test_images)]
    write_json_atomic(run.dataset / "detections_test.json", detections_to_results(detections))
    if run.features.exists():
        run.features.unlink()
    extract_features(run.dataset / "annotations", run.world / "images", DEFAULT_WEIGHTS, run.features,
                     detections=run.dataset / "detections_test.json", crop_size=run.settings.crop_size,
                     workers=1, progress=run.progress)
    run.sections.append(Section("Features", (
        f"Backbone MobileNetV2 with torchvision's ImageNet weights (the offline default; the paper uses "
        f"ResNet-101), crops of **{run.settings.crop_size} px instead of the paper's 224 px** to fit a CPU, "
        f"for every object and for the {len(detections)} simulated detections of the test images "
        f"(`features.h5`).\n")))


def stage_benchmark(run: DemoRun) -> None:
    """Baselines, ablations and the GGNN on ground-truth boxes and detections (Tables 2 and 3)."""
    from cocotasks.baselines.benchmark import BenchmarkInputs, run_benchmark
    from cocotasks.baselines.rows import EstimatorOptions

    rows = run.settings.benchmark_rows
    inputs = BenchmarkInputs(run.dataset / "annotations", run.features, detections=run.dataset / "detections_test.json")
    out = run.out / "benchmark"
    report = run_benchmark(inputs, out, rows=rows, seeds=run.settings.benchmark_seeds,
                           options=EstimatorOptions(training=TRAINING), progress=run.progress,
                           save_models=[context_row(run.settings)], workers=len(os.sched_getaffinity(0)))
    run.models.update(report.models)
    notes = "".join(f"- {n}\n" for n in report.notes)
    seeds = ", ".join(map(str, run.settings.benchmark_seeds))
    figures = [run.figure(out / "benchmark.png")] if (out / "benchmark.png").exists() else []
    run.sections.append(Section("Baselines, ablations and GGNN (Tables 2 and 3)", (
        f"Mean ± std of AP@0.5 over seeds {seeds}, on ground-truth boxes and on the simulated detections; "
        f"paper figures beside ours. Learned rows train {EPOCHS} epochs (the paper: 3 over 30,000 images; "
        f"the first learning rate held longer) of {IMAGES_PER_STEP} images per step. The object-detector "
        f"row (a Faster R-CNN per task) is left out of the demo: training 14 detectors takes longer on a CPU "
        f"than the whole demo; run it with `cocotasks benchmark --rows detector --images DIR ...`.\n\n"
        f"{report.markdown}\n{notes}"), figures))


GALLERY_ROWS = ("proposed-fusion", "proposed")  # the first one benchmarked shows its test predictions


def _show_tasks(tasks: list[int], **kwargs: object) -> list[Path]:
    from cocotasks.analysis.show import run_show

    return run_show(tasks=tasks, **kwargs)


def stage_galleries(run: DemoRun) -> None:
    """Qualitative figures (paper Fig. 3): each task's best and worst images for the GGNN, and annotators' splits."""
    from cocotasks.baselines.benchmark import predictions_dir
    from cocotasks.io.task_files import find_task_files

    row = next((r for r in GALLERY_ROWS if r in run.settings.benchmark_rows), None)
    seed = run.settings.benchmark_seeds[0]
    predictions = predictions_dir(run.out / "benchmark", row, "gt", seed) if row else None
    out = run.out / "galleries"
    tasks = list(run.settings.gallery_tasks or sorted(t for t, _ in find_task_files(run.dataset / "annotations",
                                                                                    "test")))
    arguments = {"annotations": run.dataset / "annotations", "images_dir": run.world / "images", "out": out,
                 "predictions": predictions, "votes": run.dataset / "votes_test.json", "limit": 4, "progress": False}
    workers = min(len(os.sched_getaffinity(0)), len(tasks))  # a gallery is one process's drawing: one per core
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork")) as pool:
        parts = pool.map(functools.partial(_show_tasks, **arguments), [tasks[k::workers] for k in range(workers)])
        written = sorted((p for part in parts for p in part), key=lambda p: int(p.stem.rsplit("_", 1)[1]))
    shown = [p for p in written if p.stem in {f"gallery_task_{t}" for t in GALLERY_TASKS}]
    model = f"with the predictions of the {row} row (seed {seed}, ground-truth boxes)" if row else "(no GGNN row run)"
    drawn = (f"all {len(written)} galleries are in `galleries/`" if run.settings.gallery_tasks is None else
             "only these are drawn here (`cocotasks show` draws the others)")
    run.sections.append(Section("Qualitative results (Fig. 3)", (
        f"`cocotasks show` on the test split {model}: per task, the images the model gets most right "
        f"and most wrong (true positives green, false positives red, missed preferred objects orange; each "
        f"image's top k predictions, k = the objects the majority chose, matched at IoU 0.5 as the evaluator "
        f"does), and the images where the annotators split most (majority's choice green, yes/all votes "
        f"tagged). Tasks {', '.join(map(str, GALLERY_TASKS))} below; {drawn}.\n"), [run.figure(p) for p in shown]))


def context_row(settings: DemoSettings) -> str:
    """The benchmark row whose fitted network the context stage reads (one of :data:`CONTEXT_ROWS`)."""
    found = [r for r in CONTEXT_ROWS if r in settings.benchmark_rows]
    if not found:
        raise CocoTasksError(f"the demo's benchmark rows need one of {', '.join(CONTEXT_ROWS)} for the context stage")
    return found[0]


def stage_context(run: DemoRun) -> None:
    """Scene context (paper §5): the proposed GGNN's neighbours by h⁰ against hᵀ."""
    from cocotasks.model import GGNNEstimator, load_checkpoint, scene_context
    from cocotasks.model.context_analysis import write_context
    from cocotasks.split import load_split

    seed = run.settings.benchmark_seeds[0]
    # the benchmark's own fit of the proposed network, seed and settings
    estimator = GGNNEstimator.from_state_dict(load_checkpoint(run.models[(context_row(run.settings), seed)]))
    table = scene_context(estimator, load_split(run.dataset / "annotations", "test", features=run.features))
    out = run.out / "context"
    write_context(table, out)
    wins = int((table["accuracy_hT"] > table["accuracy_h0"]).sum())  # NaN rows (too few objects) never win
    rows = [[str(r.task), f"{r.accuracy_h0:.4f}", f"{r.accuracy_hT:.4f}"] for r in table.itertuples(index=False)]
    run.sections.append(Section("Scene context learned by the GGNN (§5)", (
        f"For each task and test object, the 5 nearest objects of other test images by h⁰ and by hᵀ of the proposed "
        f"GGNN (trained as in the benchmark, seed {seed}); the COCO classes in the query's "
        f"image predict those in each neighbour's image (`cocotasks context`). hᵀ is above h⁰ for **{wins} of "
        f"{len(table)}** tasks. A small world (`--quick`) gives few test objects per task and a weak, noisy "
        f"effect.\n\n" + markdown_table(["task", "accuracy by h⁰", "accuracy by hᵀ"], rows)),
        [run.figure(out / "context.png")]))


STAGES: list[tuple[str, Callable[[DemoRun], None]]] = [
    ("world", stage_world),
    ("sampling", stage_sampling),
    ("annotation", stage_annotation),
    ("quality", stage_quality),
    ("statistics", stage_stats),
    ("features", stage_features),
    ("benchmark", stage_benchmark),
    ("galleries", stage_galleries),
    ("context", stage_context),
]


# -- report --------------------------------------------------------------------------------------------

SYNTHETIC_NOTE = (
    "**This report is about a synthetic world.** The demo world draws flat, coloured silhouettes of real COCO "
    "classes (with their real ids and supercategories), people and animals that must never be chosen, and "
    "instance attributes (size, material, damage) visible in the pixels. A hidden rule decides which objects a "
    "careful person would pick for each task — usable objects for which no clearly better one is present — and "
    "simulated annotators with their own error rates vote on them. It shows the effects of the paper: the choice "
    "depends on the other objects present and on the instance, not on its class alone, and a noisy detector is "
    "weaker than ground-truth boxes. It cannot show how well anything works on real photographs; its numbers are "
    "not comparable to the paper's, and because its preferences follow a clean rule, class-only baselines score "
    "higher than on COCO-Tasks."
)


def write_report(run: DemoRun) -> Path:
    """Write ``report/report.md`` and ``report/report.html`` from the stages' sections."""
    import markdown

    from cocotasks.io.atomic import write_text_atomic

    parts = ["# COCO-Tasks toolkit — demo report\n", SYNTHETIC_NOTE + "\n"]
    for section in run.sections:
        parts.append(f"## {section.title}\n\n{section.text}")
        parts += [f"![{Path(f).stem}]({f})\n" for f in section.figures]
    rows = [[n, f"{wall:.1f}", f"{cpu:.1f}"] for n, wall, cpu in run.timings]
    total = [sum(t[k] for t in run.timings) for k in (1, 2)]
    parts.append("## Timings\n\nWall-clock and CPU seconds (this process and its worker processes) per stage.\n\n"
                 + markdown_table(["stage", "seconds", "CPU seconds"],
                                  [*rows, ["total", f"{total[0]:.1f}", f"{total[1]:.1f}"]]))
    text = "\n".join(parts)
    write_text_atomic(run.report / "report.md", text)
    body = markdown.markdown(text, extensions=["tables"])
    html = ("<!doctype html><html><head><meta charset='utf-8'><title>COCO-Tasks demo report</title>"
            "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
            "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 8px}"
            "td{text-align:right}img{max-width:100%}</style></head><body>" + body + "</body></html>\n")
    write_text_atomic(run.report / "report.html", html)
    return run.report / "report.md"


def cpu_seconds() -> float:
    """CPU time of this process and of its finished child processes (user and system)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def run_demo(out: str | Path, quick: bool = False, seed: int = 0, progress: bool = True,
             settings: DemoSettings | None = None) -> Path:
    """Run every stage into ``out`` and return the report path."""
    from cocotasks.model.threads import configure_threads

    configure_threads(None)  # before torch loads: how idle OpenMP threads wait
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise CocoTasksError(f"{out}: exists and is not a folder")
    run = DemoRun(out, settings or (QUICK if quick else DEFAULT), seed, progress)
    out.mkdir(parents=True, exist_ok=True)
    for number, (name, stage) in enumerate(STAGES, start=1):
        if progress:
            click.echo(f"[{number}/{len(STAGES)}] {name}: {stage.__doc__.splitlines()[0]}", err=True)
        start, cpu = time.perf_counter(), cpu_seconds()
        stage(run)
        run.timings.append((name, time.perf_counter() - start, cpu_seconds() - cpu))
    return write_report(run)


@click.command()
@click.option("--out", default="demo-out", show_default=True, type=click.Path(file_okay=False),
              help="Folder for the world, the dataset, models and the report.")
@click.option("--quick", is_flag=True, help="A smaller world and benchmark (under a minute on two idle cores).")
@click.option("--seed", default=0, show_default=True, type=click.IntRange(min=0), help="Seed of the world and models.")
@click.option("--quiet", is_flag=True, help="No progress output.")
def demo(out: str, quick: bool, seed: int, quiet: bool) -> None:
    """Run the whole pipeline on the generated (synthetic) demo world and write a report."""
    start = time.perf_counter()
    report = run_demo(out, quick=quick, seed=seed, progress=not quiet)
    click.echo(f"report: {report} (and report.html) — {time.perf_counter() - start:.0f} s")
