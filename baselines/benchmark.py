"""The benchmark: every requested row × seed, trained once and evaluated on both settings, resumably.

Each (row, setting, seed) result is one small JSON file ``OUT/runs/{row}/{setting}_seed{seed}.json``
written atomically, with a fingerprint of the inputs and of the row's hyperparameters; a rerun skips
the results whose fingerprint still matches, so an interrupted run resumes where it stopped. The
per-task predictions go to ``OUT/predictions/{row}/{setting}/seed{seed}/task_{t}_test.json`` (the
format ``cocotasks evaluate`` reads). The fitted models of the rows named in ``save_models`` are kept as
the checkpoint the train command writes, ``OUT/models/{row}/seed{seed}/checkpoint_epoch{N}.pt`` (what
``cocotasks context`` and ``cocotasks predict`` read). Rows that fit the same model share one fit per seed
((e) and (f), the scene transformer and its fusion: fusion only changes how the fitted network predicts,
see :func:`training_key`). Every row is an estimator of core's contract
(:mod:`cocotasks.estimator`); the splits come from :mod:`cocotasks.split`, AP@0.5 from
:mod:`cocotasks.evaluate`.

Reduced run from Python (e.g. for the demo report)::

    from cocotasks.baselines.benchmark import REDUCED_ROWS, BenchmarkInputs, run_benchmark
    from cocotasks.baselines.rows import EstimatorOptions
    report = run_benchmark(BenchmarkInputs("world/annotations", "world/features.h5",
                                           detections="world/detections_test.json"),
                           "world/benchmark", rows=REDUCED_ROWS, seeds=(0,), progress=False,
                           options=EstimatorOptions(training={"images_per_step": 8}))
    print(report.markdown)        # Tables 2 and 3 and per-task tables; report.files lists what was written
"""

from __future__ import annotations

import copy
import hashlib
import time
from collections.abc import Collection
from concurrent.futures import as_completed
from dataclasses import asdict, dataclass, field, is_dataclass
from pathlib import Path

import orjson
from tqdm.auto import tqdm

from cocotasks.baselines.rows import (
    DETECTIONS,
    GT,
    ROWS,
    EstimatorOptions,
    Row,
    detection_setting,
    make_estimator,
    parse_rows,
    setting_kind,
)
from cocotasks.baselines.tables import BenchmarkTables, build_tables, write_tables
from cocotasks.estimator import TaskEstimator
from cocotasks.evaluate import evaluate_results, mean_ap
from cocotasks.io.atomic import write_json_atomic
from cocotasks.io.detections import check_detection_images
from cocotasks.io.errors import CocoTasksError, input_error
from cocotasks.io.feature_file import FeatureCache
from cocotasks.io.task_files import find_task_files, read_task_file
from cocotasks.model import GGNNEstimator, load_checkpoint, save_checkpoint
from cocotasks.provenance import provenance, refuse_other_settings, settings_lines, write_provenance
from cocotasks.split import DetectionFile, SplitData, load_split
from cocotasks.task_results import write_results
from cocotasks.worker_pool import can_fork, forked_pool

RUN_FORMAT = "cocotasks-benchmark-run/1"
REDUCED_ROWS = ("pick-best-class", "classifier", "joint-classifier-class", "proposed-fusion")
# estimator settings that do not change a result's meaning
RUN_ONLY_SETTINGS = ("seed", "device", "progress", "warm_start")
# run settings a rerun into the same folder may change: it adds rows, seeds or images, the others stay
RESUMABLE_SETTINGS = ("rows", "seeds", "images")


@dataclass(frozen=True)
class BenchmarkInputs:
    """What the benchmark reads: task annotations, the feature cache, and optionally detections and images.

    ``detections`` is one detections file (the ``detections`` column) or several named sets
    ``{name: file}`` (one ``detections-{name}`` column each, as the paper's Faster R-CNN and YOLO
    columns); ``detection_features`` names the feature file of a set whose detection features are not
    in ``features``.
    """

    annotations: str | Path
    features: str | Path | None
    detections: str | Path | dict[str, str | Path] | None = None
    images: str | Path | None = None
    tasks: tuple[int, ...] | None = None
    detection_features: dict[str, str | Path] = field(default_factory=dict)

    def detection_sets(self) -> dict[str, tuple[Path, Path | None]]:
        """Setting -> (detections file, its feature file) of every detection set."""
        if self.detections is None:
            return {}
        if not isinstance(self.detections, dict):
            return {DETECTIONS: (Path(self.detections), _path(self.features))}
        unknown = sorted(set(self.detection_features) - set(self.detections))
        if unknown:
            raise CocoTasksError(f"--detection-features: no detection set named {', '.join(unknown)}")
        return {detection_setting(name): (Path(path), _path(self.detection_features.get(name, self.features)))
                for name, path in self.detections.items()}


def _path(value: str | Path | None) -> Path | None:
    return None if value is None else Path(value)


@dataclass
class LoadedData:
    """The splits every row uses, loaded once: train, test candidates per setting, test ground truth."""

    train: SplitData
    test: dict[str, SplitData]
    ground_truth: dict[int, dict]
    notes: list[str] = field(default_factory=list)
    feature_tag: dict | None = None  # the feature file's tag, as a checkpoint records it


@dataclass
class BenchmarkReport:
    """What a run produced: the tables, the files written, and how many results were reused."""

    tables: BenchmarkTables
    files: list[Path]
    computed: int
    reused: int
    notes: list[str] = field(default_factory=list)
    models: dict[tuple[str, int], Path] = field(default_factory=dict)  # (row, seed) -> checkpoint of save_models

    @property
    def markdown(self) -> str:
        """Tables 2 and 3 and the per-task tables as one Markdown document."""
        return self.tables.markdown


def run_path(out: str | Path, row: str, setting: str, seed: int) -> Path:
    """Result file of one (row, setting, seed)."""
    return Path(out) / "runs" / row / f"{setting}_seed{seed}.json"


def predictions_dir(out: str | Path, row: str, setting: str, seed: int) -> Path:
    """Folder of the per-task prediction files of one (row, setting, seed)."""
    return Path(out) / "predictions" / row / setting / f"seed{seed}"


def model_dir(out: str | Path, row: str, seed: int) -> Path:
    """Folder of the saved fitted model (one train-command checkpoint) of one (row, seed)."""
    return Path(out) / "models" / row / f"seed{seed}"


def _checkpoint_in(folder: Path) -> Path | None:
    found = list(folder.glob("checkpoint_epoch*.pt"))
    return found[0] if len(found) == 1 else None


def saved_model(out: str | Path, row: str, seed: int, fingerprint: str) -> Path | None:
    """The checkpoint saved for (row, seed) when it was fitted on the same inputs and settings (its tensors
    are mapped, not read: only its ``run`` record is wanted)."""
    path = _checkpoint_in(model_dir(out, row, seed))
    return path if path and load_checkpoint(path, mmap=True)["run"].get("fingerprint") == fingerprint else None


def _split_image_ids(annotations: str | Path, split: str, loaded: dict[int, dict]) -> set[int]:
    """Image ids of every task file of ``split`` (reusing the files already read)."""
    return {img["id"] for (task, _), path in find_task_files(annotations, split).items()
            for img in (loaded[task] if task in loaded else read_task_file(path))["images"]}


def _settings_of(row: Row, inputs: BenchmarkInputs) -> tuple[str, ...]:
    """The settings a row runs in with these inputs: ground-truth boxes, and each detection set's column
    for a row reading detections; the object detector finds its own boxes, once, in the first set's column."""
    sets = list(inputs.detection_sets())
    settings = []
    for setting, reads in row.reads.items():
        if setting == GT:
            settings.append(GT)
        elif reads == GT:
            settings.append(sets[0] if sets else DETECTIONS)
        else:
            settings += sets
    return tuple(settings)


def load_data(inputs: BenchmarkInputs, rows: list[str], finetune: bool = False) -> LoadedData:
    """Check every input and load the splits, so that bad input fails before any training starts.

    ``finetune``: the learned rows train their backbone from the images (the splits carry image paths).
    """
    needs_images = [r for r in rows if ROWS[r].needs_images]
    if finetune and inputs.images is None:
        raise CocoTasksError("--finetune trains from the pixels: give the images folder (--images DIR)")
    if needs_images and inputs.images is None:
        raise CocoTasksError(f"row {needs_images[0]!r} learns from the pixels: give the images folder (--images DIR)")
    if inputs.features is None and not finetune:
        raise CocoTasksError("the learned rows read cached features: give --features FILE (or use --finetune)")
    tasks = list(inputs.tasks) if inputs.tasks else None
    images = inputs.images if needs_images or finetune else None
    cache = FeatureCache(inputs.features) if inputs.features is not None else None
    test = {GT: load_split(inputs.annotations, "test", features=cache, tasks=tasks, images_dir=images)}
    tasks = list(test[GT].tasks)
    train_files = find_task_files(inputs.annotations, "train")
    missing = [t for t in tasks if (t, "train") not in train_files]
    if missing:
        raise input_error(inputs.annotations, None, f"no train annotations for tasks {missing}")
    train = load_split(inputs.annotations, "train", features=cache, tasks=tasks, images_dir=images)
    notes = []
    sets = inputs.detection_sets()
    if sets:
        test_ids = _split_image_ids(inputs.annotations, "test", test[GT].task_files)
        train_ids = _split_image_ids(inputs.annotations, "train", train.task_files)
    caches = {_path(inputs.features): cache}  # each feature file opened once, whichever sets name it
    for setting, (path, features) in sets.items():
        detections = DetectionFile.read(path)
        note = check_detection_images(path, detections.frame, test_ids, train_ids)
        notes += [note] if note else []
        if any(DETECTIONS in ROWS[r].reads.values() for r in rows):
            if features is not None and features not in caches:
                caches[features] = FeatureCache(features)
                if cache is not None:
                    caches[features].check_tag(cache.tag, f"the features {inputs.features}")
            set_cache = cache if features is None else caches[features]
            test[setting] = test[GT].with_detections(detections, features=set_cache if cache is not None else None,
                                                     images_dir=inputs.images if finetune else None)
    return LoadedData(train, test, test[GT].task_files, notes, asdict(cache.tag) if cache is not None else None)


def _file_stats(inputs: BenchmarkInputs, tasks: list[int]) -> list[list]:
    files = [Path(f) for f in (inputs.features, *(p for pair in inputs.detection_sets().values() for p in pair))
             if f is not None]
    found = find_task_files(inputs.annotations)
    files += [found[(t, s)] for t in tasks for s in ("train", "test") if (t, s) in found]
    stats = []
    for f in files:
        info = f.stat()
        stats.append([f.name, info.st_size, info.st_mtime_ns])
    return stats


def _plain(value: object) -> object:
    return asdict(value) if is_dataclass(value) else value


def row_settings(row: str, options: EstimatorOptions) -> dict:
    """The row's hyperparameters, as its estimator reports them (less :data:`RUN_ONLY_SETTINGS`)."""
    return {k: _plain(v) for k, v in sorted(make_estimator(row, 0, options).get_params().items())
            if k not in RUN_ONLY_SETTINGS}


def row_fingerprint(row: str, settings: dict, input_stats: list[list]) -> str:
    """Hash of the inputs and of the row's :func:`row_settings`: a stored result is reused only when it matches."""
    payload = orjson.dumps({"row": row, "settings": settings, "inputs": input_stats},
                           option=orjson.OPT_SORT_KEYS, default=str)
    return hashlib.sha256(payload).hexdigest()[:20]


def training_key(row: str, settings: dict) -> str:
    """Rows with the same key fit the same model: a learned row's ``model.fusion`` (in its :func:`row_settings`)
    only changes how the fitted network predicts (the mean of its two heads), so (e) and (f) fit one network per
    seed, bit for bit."""
    if not isinstance(settings.get("model"), dict):
        return row
    return orjson.dumps({**settings, "model": {**settings["model"], "fusion": None}},
                        option=orjson.OPT_SORT_KEYS, default=str).decode()


def predicting_as(fitted: TaskEstimator, row: str, seed: int, options: EstimatorOptions) -> TaskEstimator:
    """``fitted`` predicting as ``row``, a row of the same :func:`training_key` (it shares the fitted network)."""
    twin = copy.copy(fitted)
    twin.model = make_estimator(row, seed, options).model
    return twin


def finished_run(path: Path, fingerprint: str) -> dict | None:
    """The stored result at ``path`` when it is complete and made from the same inputs and settings."""
    if not path.is_file():
        return None
    try:
        doc = orjson.loads(path.read_bytes())
    except orjson.JSONDecodeError:
        return None
    if doc.get("format") != RUN_FORMAT or doc.get("fingerprint") != fingerprint:
        return None
    return doc


def _save_model(estimator: GGNNEstimator, out: Path, row: str, seed: int, fingerprint: str,
                feature_tag: dict | None) -> None:
    """Keep a fitted learned row as the train command's checkpoint, in place of any older one."""
    folder = model_dir(out, row, seed)
    for old in folder.glob("checkpoint_epoch*.pt"):
        old.unlink()
    reads_features = estimator.model.visual_input == "phi" and estimator.finetune is None
    run = {"benchmark_row": row, "seed": seed, "fingerprint": fingerprint}
    save_checkpoint(folder, estimator, run, feature_tag if reads_features else None)


@dataclass(frozen=True)
class Pending:
    """What one row still has to write for a seed: its results (setting, file) and maybe its model."""

    row: str
    paths: list[tuple[str, Path]]
    fingerprint: str
    save: bool


def _run_one(seed: int, rows: list[Pending], data: LoadedData, out: Path, options: EstimatorOptions) -> None:
    """Fit the first row's estimator once for ``seed``; write every row's model and results from it."""
    started = time.perf_counter()
    fitted = make_estimator(rows[0].row, seed, options).fit(data.train)
    fit_seconds = time.perf_counter() - started
    for pending in rows:
        row = ROWS[pending.row]
        estimator = fitted if pending.row == rows[0].row else predicting_as(fitted, pending.row, seed, options)
        if pending.save:  # before the results: a result beside a missing or older model refits it
            _save_model(estimator, out, row.name, seed, pending.fingerprint, data.feature_tag)
        for setting, path in pending.paths:
            started = time.perf_counter()
            reads = row.reads[setting_kind(setting)]
            results = estimator.predict_results(data.test[GT if reads == GT else setting])
            write_results(results, predictions_dir(out, row.name, setting, seed), "test")
            ap = evaluate_results(data.ground_truth, results)
            masked = all("segmentation" in r for rows in results.values() for r in rows) and any(results.values())
            mask_ap = evaluate_results(data.ground_truth, results, "segm") if masked else {}
            write_json_atomic(path, {
                "format": RUN_FORMAT, "row": row.name, "label": row.label, "setting": setting, "seed": seed,
                "fingerprint": pending.fingerprint, "ap50": {str(t): v for t, v in ap.items()},
                "map50": mean_ap(ap.values()), "mask_ap50": {str(t): v for t, v in mask_ap.items()},
                "mask_map50": mean_ap(mask_ap.values()), "fit_seconds": round(fit_seconds, 2),
                "fitted_as": rows[0].row, "predict_seconds": round(time.perf_counter() - started, 2)}, indent=True)


_WORKER: dict[str, object] = {}  # in a worker process: the data, folder and options it was forked with


def _start_worker(data: LoadedData, out: Path, options: EstimatorOptions) -> None:
    import torch

    torch.set_num_threads(1)
    _WORKER.update(data=data, out=out, options=options)


def _run_in_worker(seed: int, rows: list[Pending]) -> None:
    _run_one(seed, rows, _WORKER["data"], _WORKER["out"], _WORKER["options"])


def _run_jobs(jobs: list[tuple[tuple[str, int], list[Pending]]], data: LoadedData, out: Path,
              options: EstimatorOptions, workers: int, progress: bool) -> None:
    """Run the fits, one after the other or in ``workers`` forked processes of one torch thread each.

    A fit is hundreds of small operations a step, so two threads on one fit mostly wait for each other;
    two fits side by side keep both cores busy. The fits start in the order given (:func:`longest_first`).
    Every fit seeds its own generators, so the results are the same in any order and either way. Forked
    workers share the loaded data; on CUDA, or where processes cannot fork, the fits run in this process.
    """
    bar = tqdm(total=len(jobs), desc="benchmark", unit="fit", disable=not progress)
    if workers <= 1 or len(jobs) <= 1 or not can_fork() or options.device != "cpu":
        for (_, seed), pending in jobs:
            bar.set_postfix_str(f"{'+'.join(p.row for p in pending)} seed {seed}")
            _run_one(seed, pending, data, out, options)
            bar.update()
        bar.close()
        return
    pool = forked_pool(min(workers, len(jobs)), _start_worker, (data, out, options))
    try:
        for future in as_completed([pool.submit(_run_in_worker, seed, pending) for (_, seed), pending in jobs]):
            future.result()
            bar.update()
    finally:
        pool.shutdown(cancel_futures=True)
        bar.close()


def longest_first(jobs: dict[tuple[str, int], list[Pending]]) -> list[tuple[tuple[str, int], list[Pending]]]:
    """The fits by their row's :attr:`~cocotasks.baselines.rows.Row.fit_cost`, longest first (rows of equal cost
    in the order given): workers that take the next fit as they finish then end together, where fits in row
    order leave the last long fit running alone."""
    return sorted(jobs.items(), key=lambda job: -ROWS[job[1][0].row].fit_cost)


def run_record(inputs: BenchmarkInputs, rows: list[str], seeds: Collection[int], options: EstimatorOptions,
               tasks: list[int]) -> dict:
    """The run's :mod:`~cocotasks.provenance` record: the settings its results depend on (the detector's only
    when its row runs) and the inputs' hashes (changed inputs are no refusal: the results they touch are
    recomputed, by their fingerprints)."""
    settings = {"rows": list(rows), "seeds": list(seeds), "tasks": tasks, "protocol": options.protocol,
                "epochs": options.training.get("epochs", "preset"),
                "images_per_step": options.training.get("images_per_step", 1),
                "training": {k: v for k, v in options.training.items() if k not in ("epochs", "images_per_step")},
                "finetune": asdict(options.finetune) if options.finetune else None,
                "detector": dict(options.detector) if any(ROWS[r].needs_images for r in rows) else None,
                "features": inputs.features and Path(inputs.features).name,
                "images": inputs.images and str(inputs.images)}
    sets = {setting: pair[0] for setting, pair in inputs.detection_sets().items()}
    sets |= {f"{setting} features": pair[1] for setting, pair in inputs.detection_sets().items()
             if pair[1] != _path(inputs.features)}
    return provenance("benchmark", settings, {"annotations": inputs.annotations, "features": inputs.features,
                                              **sets})


def run_benchmark(inputs: BenchmarkInputs, out: str | Path, rows: list[str] | tuple[str, ...] | None = None,
                  seeds: list[int] | tuple[int, ...] = (0, 1, 2), options: EstimatorOptions | None = None,
                  progress: bool = True, save_models: Collection[str] = (), workers: int = 1) -> BenchmarkReport:
    """Train and evaluate ``rows`` for ``seeds``; write results, tables and the chart.

    By default every row the inputs allow runs (the detector only with ``inputs.images``).
    Rows marked ``single_seed`` (the object detector, trained once as in the paper) use the first seed.
    ``save_models``: learned rows among those run whose fitted models are kept (``report.models``).
    ``workers``: fits run in this many processes at once, each with one torch thread (see :func:`_run_jobs`).
    """
    notes = []
    if rows:
        rows = parse_rows(",".join(rows))
    else:
        rows = parse_rows(None)
        if inputs.images is None:
            notes += [f"{r}: not run (needs the images, --images DIR)" for r in rows if ROWS[r].needs_images]
            rows = [r for r in rows if not ROWS[r].needs_images]
    if not seeds:
        raise CocoTasksError("--seeds: give at least one seed")
    options = options or EstimatorOptions()
    for name in save_models:
        if name not in rows or not isinstance(make_estimator(name, 0, options), GGNNEstimator):
            raise CocoTasksError(f"--save-models: {name!r} is not a learned row of this run ({', '.join(rows)})")
    out = Path(out)
    data = load_data(inputs, rows, finetune=options.finetune is not None)
    notes += data.notes
    record = run_record(inputs, rows, seeds, options, sorted(data.ground_truth))
    refuse_other_settings(out, record, ignored=RESUMABLE_SETTINGS)
    stats = _file_stats(inputs, sorted(data.ground_truth))
    jobs: dict[tuple[str, int], list[Pending]] = {}  # (training key, seed) -> the rows fitted by one fit
    done, reused = [], 0
    for name in rows:
        row = ROWS[name]
        params = row_settings(name, options)
        fingerprint, key = row_fingerprint(name, params, stats), training_key(name, params)
        save = name in save_models
        for seed in (seeds[:1] if row.single_seed else seeds):
            paths = [(setting, run_path(out, name, setting, seed)) for setting in _settings_of(row, inputs)]
            refit = save and saved_model(out, name, seed, fingerprint) is None
            pending = [(s, p) for s, p in paths if refit or finished_run(p, fingerprint) is None]
            reused += len(paths) - len(pending)
            done += [p for _, p in paths]
            if pending:
                jobs.setdefault((key, seed), []).append(Pending(name, pending, fingerprint, save))
    _run_jobs(longest_first(jobs), data, out, options, workers, progress)
    models = {(name, seed): _checkpoint_in(model_dir(out, name, seed)) for name in save_models for seed in seeds}
    runs = [orjson.loads(p.read_bytes()) for p in done]
    tables = build_tables(runs, rows, sorted(data.ground_truth))
    if inputs.detections is None:
        notes += [f"{r}: {s} not run (needs --detections)" for r in rows for s in ROWS[r].settings
                  if s not in _settings_of(ROWS[r], inputs)]
    files = [write_provenance(out, record), *write_tables(tables, out, settings_lines(record), notes)]
    computed = sum(len(p.paths) for pending in jobs.values() for p in pending)
    return BenchmarkReport(tables, files, computed, reused, notes, models)
