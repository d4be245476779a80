"""Quality-control trial on a demo world, whose truth is known: how right is each aggregation, at what cost.

A crowd of careful and unreliable annotators (see :func:`~cocotasks.demo.simulated_annotators.make_panel`) votes on
every (task, image) of the world's lists; each item is served to the crowd in its own random order,
so "5 votes" means the first five of that order, as a campaign queue would hand it out. The same
crowd with its unreliable members replaced by careful ones is the clean reference. A share of the
items is set aside as gold; accuracy is measured on the others, object by object, against the hidden
truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from cocotasks.aggregation import dawid_skene
from cocotasks.demo.queue_simulation import Campaign, QueueResult, export_accuracy, first_votes, simulate_queue
from cocotasks.demo.simulated_annotators import Annotator, make_panel
from cocotasks.demo.world_panel import WorldPanel
from cocotasks.io.task_files import find_task_files, read_task_file
from cocotasks.qualification import COUNTING, QualificationRule, qualification
from cocotasks.quality import gold_accuracy, gold_flagged
from cocotasks.stopping import DEFAULT_POLICY, StopRule
from cocotasks.vote_table import VoteTable, least_agreed_share

Ballots = dict[str, dict[int, int]]
FIXED_SERIES = "Dawid–Skene of K"
STOP_SERIES = "stop when confident"
QUALIFIED_SERIES = "stop when confident, qualification"
CLEAN = ", clean crowd"


@dataclass(frozen=True)
class TrialSettings:
    """The crowd and the campaign rules of one trial."""

    careful: int = 5
    unreliable: int = 2
    annotators_per_item: int = 5
    max_annotators_per_item: int = 9
    agreement_target: float = 0.75
    gold_rate: float = 0.05
    seed: int = 0
    stop_annotators: tuple[int, int] = (2, 7)  # K and M of stop-when-confident
    stop_confidences: tuple[float, ...] = (0.9, 0.95, 0.99)
    refit_every: int = 500  # counted votes between refits of the annotator model
    refit_growth: float = 0.1  # and at least this share of the votes it has seen
    policy: str = DEFAULT_POLICY
    qualification: QualificationRule = QualificationRule(jobs=5, pass_score=0.8)


@dataclass(frozen=True)
class TrialItem:
    """One (task, image): its objects, their hidden answers, every crowd member's votes and the serving order."""

    task: int
    image_id: int
    truth: dict[int, int]
    votes: Ballots
    clean: Ballots
    order: list[str]


@dataclass(frozen=True)
class TrialRow:
    """One method's result: accuracy against the truth and votes spent per item (gold included); ``series``
    names the line of the plot a row belongs to (rows without one are single points)."""

    method: str
    accuracy: float
    votes_per_item: float
    series: str = ""


def crowd(settings: TrialSettings, world_seed: int) -> tuple[list[Annotator], list[Annotator]]:
    """The trial's crowd and its clean twin (unreliable members replaced by careful ones of their own rates)."""
    size = settings.careful + settings.unreliable
    mixed = make_panel(np.random.default_rng([world_seed, 4]), settings.careful, settings.unreliable)
    return mixed, make_panel(np.random.default_rng([world_seed, 4]), size)


def trial_items(world_dir: str | Path, settings: TrialSettings, progress: bool = False) -> list[TrialItem]:
    """Every (task, image) of the world's task files, voted on by the whole crowd and its clean twin."""
    base = WorldPanel.load(world_dir)
    mixed, clean = crowd(settings, base.seed)
    voters = WorldPanel(base.seed, mixed, base.attributes)
    careful = WorldPanel(base.seed, clean, base.attributes)
    names = voters.names
    items = []
    files = sorted(find_task_files(Path(world_dir) / "annotations").items())
    for (task, _split), path in tqdm(files, desc="trial votes", unit="file", disable=not progress, leave=False):
        data = read_task_file(path, validate=False)
        objects: dict[int, list[int]] = {}
        for ann in data["annotations"]:
            if not ann["iscrowd"] and ann["id"] in base.attributes:
                objects.setdefault(ann["image_id"], []).append(ann["id"])
        for image_id, ann_ids in sorted(objects.items()):
            rng = np.random.default_rng([settings.seed, 7, task, image_id])
            truth = dict(zip(ann_ids, map(int, voters.truth(task, ann_ids)), strict=True))
            order = [names[i] for i in rng.permutation(len(names))]
            items.append(TrialItem(task, image_id, truth, voters.votes(task, image_id, ann_ids),
                                   careful.votes(task, image_id, ann_ids), order))
    return items


def _table(items: list[TrialItem], voters: list[list[str]], clean: bool = False) -> VoteTable:
    votes: dict[int, dict[int, Ballots]] = {}
    for item, names in zip(items, voters, strict=True):
        source = item.clean if clean else item.votes
        votes.setdefault(item.task, {})[item.image_id] = {n: source[n] for n in names}
    return VoteTable.from_votes(votes)


def _accuracy(items: list[TrialItem], table: VoteTable, labels: np.ndarray) -> float:
    truth = {(i.task, i.image_id, a): t for i in items for a, t in i.truth.items()}
    expected = np.array([truth[tuple(k)] for k in table.keys.tolist()])
    return float((labels == expected).mean())


def _adaptive(item: TrialItem, settings: TrialSettings, size: int) -> list[str]:
    count = min(settings.annotators_per_item, size)
    while count < min(settings.max_annotators_per_item, size) and least_agreed_share(
            _table([item], [item.order[:count]])) < settings.agreement_target:
        count += 1
    return item.order[:count]


def _serve_gold(gold: list[TrialItem], jobs: dict[str, int], rng: np.random.Generator,
                clean: bool = False) -> tuple[VoteTable, dict[tuple[int, int, int], int], int]:
    """Serve each annotator (in the order of ``jobs``) ``jobs[name]`` random gold items, all of them when there are
    fewer: their votes as a table of gold votes, the served objects' true answers, and how many jobs were served."""
    served: dict[int, dict[int, Ballots]] = {}
    answers = {}
    count = 0
    for name, wanted in jobs.items():
        for index in rng.choice(len(gold), min(len(gold), wanted), replace=False).tolist():
            item = gold[index]
            served.setdefault(item.task, {}).setdefault(item.image_id, {})[name] = (item.clean if clean
                                                                                      else item.votes)[name]
            answers.update({(item.task, item.image_id, a): t for a, t in item.truth.items()})
            count += 1
    raw = VoteTable.from_votes(served)
    return replace(raw, gold=np.ones(raw.n_votes, dtype=bool)), answers, count


def _suspended_by_gold(gold: list[TrialItem], first: list[list[str]], settings: TrialSettings,
                       names: list[str]) -> tuple[set[str], int]:
    """Who the gold rule suspends, and how many gold jobs were served: ⌈rate × jobs⌉ gold items each."""
    jobs = {n: math.ceil(settings.gold_rate * sum(n in f for f in first)) for n in names}
    table, answers, count = _serve_gold(gold, jobs, np.random.default_rng([settings.seed, 8]))
    return {n for n, result in gold_accuracy(table, answers).items() if gold_flagged(result)}, count


def split_gold(items: list[TrialItem], settings: TrialSettings) -> tuple[list[TrialItem], list[TrialItem]]:
    """(campaign items, gold items): a random ``gold_rate`` share of the items is gold."""
    is_gold = np.random.default_rng([settings.seed, 9]).random(len(items)) < settings.gold_rate
    return ([i for i, g in zip(items, is_gold, strict=True) if not g],
            [i for i, g in zip(items, is_gold, strict=True) if g])


def run_trial(items: list[TrialItem], settings: TrialSettings) -> list[TrialRow]:
    """Accuracy and votes per item of each quality-control method on the campaign (non-gold) items."""
    names = sorted(items[0].order) if items else []
    items, gold = split_gold(items, settings)
    k, size = settings.annotators_per_item, len(names)
    first = [i.order[:k] for i in items]
    rows = []

    def add(method: str, voters: list[list[str]], labels_of, clean: bool = False, extra: int = 0,
            series: str = "") -> None:
        table = _table(items, voters, clean)
        spent = sum(len(v) for v in voters) + extra
        rows.append(TrialRow(method, _accuracy(items, table, labels_of(table)), spent / len(items), series))

    add(f"majority of {k}, clean crowd", first, lambda t: t.majority(), clean=True)
    add(f"majority of {k}", first, lambda t: t.majority())
    add(f"Dawid–Skene of {k}, per task", first, _per_task_labels)
    add(f"Dawid–Skene of {k}", first, lambda t: dawid_skene(t).labels, series=FIXED_SERIES)
    fixed = min(k + 2, size)
    add(f"majority of {fixed}", [i.order[:fixed] for i in items], lambda t: t.majority())
    add(f"majority, adaptive {k}→{settings.max_annotators_per_item} (target {settings.agreement_target:g})",
        [_adaptive(i, settings, size) for i in items], lambda t: t.majority())
    suspended, gold_jobs = _suspended_by_gold(gold, first, settings, names)
    kept = [[n for n in i.order if n not in suspended][:k] for i in items]
    wasted = sum(sum(n in suspended for n in f) for f in first)
    add(f"majority of {k}, suspension by gold ({len(suspended)} suspended)", kept, lambda t: t.majority(),
        extra=wasted + gold_jobs)
    return rows


def _per_task_labels(table: VoteTable) -> np.ndarray:
    labels = np.zeros(table.n_items, dtype=np.int8)
    for _task, items, part in table.by_task():
        labels[items] = dawid_skene(part).labels
    return labels


def majority_curve(items: list[TrialItem], settings: TrialSettings, sizes: list[int]) -> list[TrialRow]:
    """Majority of the first n votes, for each n in ``sizes``, on the campaign (non-gold) items."""
    items = split_gold(items, settings)[0]
    rows = []
    for n in sizes:
        table = _table(items, [i.order[:n] for i in items])
        rows.append(TrialRow(f"majority of {n}", _accuracy(items, table, table.majority()), float(n)))
    return rows


def qualification_held_out(gold: list[TrialItem], names: list[str], settings: TrialSettings,
                           clean: bool = False) -> tuple[set[str], int]:
    """Whom qualification holds out, and the gold jobs it served: N random gold items for each annotator
    (all of them when there are fewer)."""
    if not gold:
        return set(), 0
    rule = replace(settings.qualification, jobs=min(settings.qualification.jobs, len(gold)))
    table, answers, count = _serve_gold(gold, dict.fromkeys(names, rule.jobs),
                                        np.random.default_rng([settings.seed, 10]), clean)
    status = qualification(table, answers, rule)
    return set(status["annotator"][~status["status"].isin(COUNTING)]), count


def trial_campaign(items: list[TrialItem], names: list[str], clean: bool = False) -> Campaign:
    """The queue simulation's campaign of (campaign) ``items`` voted on by ``names``: the crowd, or its clean twin."""
    return Campaign.from_ballots(names, [i.clean if clean else i.votes for i in items], [i.truth for i in items],
                                 [i.order for i in items])


def stopping_rows(items: list[TrialItem], settings: TrialSettings,
                  crowds: tuple[bool, ...] = (False, True)) -> list[TrialRow]:
    """Dawid–Skene of a fixed K = 3, 5, 7 (the unreliable crowd's 5 is :func:`run_trial`'s) and stop when
    confident at each C, without and with qualification, on the crowd and on its clean twin (campaign items).
    ``crowds``: which of them, in order (``False`` the crowd, ``True`` its clean twin); each is independent."""
    names = sorted(items[0].order) if items else []
    items, gold = split_gold(items, settings)
    if not items:
        return []
    k, m = settings.stop_annotators
    rows = []
    for clean in crowds:
        suffix = CLEAN if clean else ""
        campaign = trial_campaign(items, names, clean)
        for n in (3, 5, 7) if clean else (3, 7):
            rows.append(TrialRow(f"Dawid–Skene of {n}{suffix}", export_accuracy(campaign, first_votes(campaign, n)),
                                 float(n), FIXED_SERIES + suffix))
        runs: dict[tuple[float, frozenset[str]], QueueResult] = {}  # nobody held out: the same campaign again
        for qualify in (False, True):
            held, gold_jobs = qualification_held_out(gold, names, settings, clean) if qualify else (set(), 0)
            rule = settings.qualification
            extra = (f", qualification ({min(rule.jobs, len(gold))} gold jobs, pass {rule.pass_score:g}; "
                     f"{len(held)} held out)" if qualify else "")
            for c in settings.stop_confidences:
                key = c, frozenset(held)
                if key not in runs:
                    runs[key] = simulate_queue(campaign, StopRule(k, m, c), settings.refit_every, settings.policy,
                                               held, settings.refit_growth)
                result = runs[key]
                rows.append(TrialRow(f"stop when confident {k}→{m}, C {c:g}{extra}{suffix}", result.accuracy,
                                     result.votes_per_item + gold_jobs / len(items),
                                     (QUALIFIED_SERIES if qualify else STOP_SERIES) + suffix))
    return rows
