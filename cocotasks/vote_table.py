"""The vote table: every 0/1 vote of a campaign as one row, and the arithmetic every consumer shares.

Columns per vote: ``task``, ``image``, ``object`` (COCO annotation id), ``annotator`` (a code into
``names``, in order of first appearance) and ``vote``; ``gold`` marks votes on gold items and
``suspended`` the annotators whose votes do not count. An *item* is one (task, image, object): ``keys``
holds one row per item, sorted, and ``item`` each vote's row there. Crowd-kit's long frame (``task``,
``worker``, ``label``) in numpy columns; nested dicts exist only in the files (:mod:`cocotasks.io.votes`).
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from itertools import chain, compress
from pathlib import Path

import numpy as np
import pandas as pd

from cocotasks.io.errors import input_error
from cocotasks.io.votes import Votes, read_votes


@dataclass(frozen=True, eq=False)
class VoteTable:
    """Votes in long form; see the module. Every per-vote column has one entry per vote."""

    task: np.ndarray
    image: np.ndarray
    object: np.ndarray
    annotator: np.ndarray
    vote: np.ndarray
    names: tuple[str, ...]
    gold: np.ndarray | None = None  # None: no vote is on a gold item
    suspended: np.ndarray | None = None  # None: nobody is suspended

    def __post_init__(self) -> None:
        if self.gold is None:
            object.__setattr__(self, "gold", np.zeros(len(self.vote), dtype=bool))
        if self.suspended is None:
            object.__setattr__(self, "suspended", np.zeros(len(self.names), dtype=bool))

    @classmethod
    def from_votes(cls, votes: Votes) -> VoteTable:
        """From the raw-votes shape ``{task: {image_id: {annotator: {ann_id: 0|1}}}}``, in its order."""
        per_task, images, per_image, annotators, ballots = [], [], [], [], []
        for by_image in votes.values():
            per_task.append(len(by_image))
            images.extend(by_image)
            for by_annotator in by_image.values():
                per_image.append(len(by_annotator))
                annotators.extend(by_annotator)
                ballots.extend(by_annotator.values())
        task = np.repeat(np.repeat(np.fromiter(votes, np.int64, len(votes)), per_task), per_image)
        image = np.repeat(np.fromiter(images, np.int64, len(images)), per_image)
        cast = np.fromiter(map(len, ballots), np.int64, len(ballots)) > 0  # an empty ballot casts no vote
        ballots = list(compress(ballots, cast.tolist()))
        return _from_ballots(task[cast], image[cast], np.array(annotators, dtype=object)[cast], ballots,
                             chain.from_iterable(map(dict.values, ballots)))

    @classmethod
    def concat(cls, tables: Sequence[VoteTable]) -> VoteTable:
        """The votes of ``tables`` one after the other (annotators renumbered in order of first appearance)."""
        names = [n for t in tables for n in t.names]
        codes, unique = pd.factorize(np.array(names, dtype=object))
        offsets = np.cumsum([0, *(len(t.names) for t in tables)])
        annotator = np.concatenate([codes[offset + t.annotator] for t, offset in zip(tables, offsets, strict=False)])
        suspended = np.zeros(len(unique), dtype=bool)
        for t, offset in zip(tables, offsets, strict=False):
            suspended[codes[offset:offset + len(t.names)][t.suspended]] = True
        return cls(*(np.concatenate([getattr(t, c) for t in tables]) for c in ("task", "image", "object")),
                   annotator.astype(np.int64), np.concatenate([t.vote for t in tables]),
                   tuple(str(n) for n in unique), np.concatenate([t.gold for t in tables]), suspended)

    def to_votes(self) -> Votes:
        """The raw-votes shape, for writing a file (the campaign export's ``votes_{split}.json``)."""
        out: Votes = {}
        for task, image, ann, code, vote in zip(self.task.tolist(), self.image.tolist(), self.object.tolist(),
                                                self.annotator.tolist(), self.vote.tolist(), strict=True):
            out.setdefault(task, {}).setdefault(image, {}).setdefault(self.names[code], {})[ann] = vote
        return out

    @property
    def n_votes(self) -> int:
        """Number of votes."""
        return len(self.vote)

    @property
    def n_items(self) -> int:
        """Number of (task, image, object) items."""
        return len(self.keys)

    @property
    def n_workers(self) -> int:
        """Number of annotators."""
        return len(self.names)

    @cached_property
    def _items(self) -> tuple[np.ndarray, np.ndarray]:
        """Each vote's item and the sorted item keys, from one factorisation of the packed (task, image, object);
        a table of a few items (one item's votes, on the server's hot path) through a sorted set of its triples."""
        if self.n_votes < FEW:
            triples = list(zip(self.task.tolist(), self.image.tolist(), self.object.tolist(), strict=True))
            keys = sorted(set(triples))
            row = {key: n for n, key in enumerate(keys)}
            return (np.fromiter(map(row.__getitem__, triples), np.int64, len(triples)),
                    np.array(keys, dtype=np.int64).reshape(-1, 3))
        columns = [_sorted_codes(c) for c in (self.task, self.image, self.object)]
        packed = np.zeros(self.n_votes, dtype=np.int64)
        for codes, unique in columns:
            packed = packed * len(unique) + codes
        item, items = _sorted_codes(packed)
        keys = np.zeros((len(items), 3), dtype=np.int64)
        for n, (_codes, unique) in reversed(list(enumerate(columns))):
            keys[:, n] = unique[items % len(unique)]
            items = items // len(unique)
        return item.astype(np.int64), keys

    @property
    def item(self) -> np.ndarray:
        """Per vote: its item's row of :attr:`keys`."""
        return self._items[0]

    @property
    def keys(self) -> np.ndarray:
        """One (task, image_id, ann_id) row per item, sorted."""
        return self._items[1]

    @cached_property
    def _counts(self) -> tuple[np.ndarray, np.ndarray]:
        yes = np.bincount(self.item, weights=self.vote, minlength=self.n_items).astype(np.int64)
        return yes, np.bincount(self.item, minlength=self.n_items).astype(np.int64)

    def counts(self) -> tuple[np.ndarray, np.ndarray]:
        """The tally per item: (yes votes, all votes)."""
        return self._counts

    def vote_share(self) -> np.ndarray:
        """Per item: the share of its annotators who chose it (the majority's soft label)."""
        yes, total = self.counts()
        return yes / np.maximum(total, 1)

    def majority(self, min_votes: int | None = None, k: int | None = None) -> np.ndarray:
        """Per item: :func:`majority` of its tally."""
        return majority(*self.counts(), min_votes, k)

    def others_majority(self) -> tuple[np.ndarray, np.ndarray]:
        """Per vote: whether the *other* voters of its item decide (at least one, no tie), and their majority."""
        yes, total = self.counts()
        others_n = total[self.item] - 1
        others_k = yes[self.item] - self.vote
        return (others_n >= 1) & (2 * others_k != others_n), majority(others_k, others_n)

    def select(self, keep: np.ndarray) -> VoteTable:
        """The votes where ``keep`` (a per-vote mask) holds; annotators keep their codes."""
        return VoteTable(self.task[keep], self.image[keep], self.object[keep], self.annotator[keep],
                         self.vote[keep], self.names, self.gold[keep], self.suspended)

    def counted(self) -> VoteTable:
        """The suspended-annotator filter: the votes that count, neither on gold items nor by suspended annotators
        (the table itself when every vote counts)."""
        if not (self.gold.any() or self.suspended.any()):
            return self
        return self.select(~self.gold & ~self.suspended[self.annotator])

    def task_items(self) -> list[tuple[int, slice]]:
        """Per task: its number and its slice of the (sorted) items."""
        tasks, starts = np.unique(self.keys[:, 0], return_index=True)
        bounds = [*starts.tolist(), self.n_items]
        return [(task, slice(bounds[n], bounds[n + 1])) for n, task in enumerate(tasks.tolist())]

    def by_task(self) -> Iterator[tuple[int, slice, VoteTable]]:
        """Per task: its number, its slice of the items, and its votes (a table of that task only)."""
        for task, items in self.task_items():
            yield task, items, self.select(self.task == task)


FEW = 256  # below this many votes a sorted set of (task, image, object) beats three factorisations
SMALL = 4096  # below this many values numpy's sort beats pandas' hash table (whose fixed cost is ~70 µs a call)


def _sorted_codes(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(codes, sorted unique values) of an integer array, as ``pd.factorize(values, sort=True)``; a small table
    (one item's votes, on the server's hot path) through ``np.unique``."""
    if len(values) < SMALL:
        unique, codes = np.unique(values, return_inverse=True)
        return codes.reshape(-1), unique
    return pd.factorize(values, sort=True)


def read_vote_table(path: str | Path) -> VoteTable:
    """Read a raw-votes file into a :class:`VoteTable` (ids beyond 64 bits are an error)."""
    votes = read_votes(path)
    try:
        return VoteTable.from_votes(votes)
    except OverflowError:
        raise input_error(path, None, "an id does not fit in 64 bits") from None


def expand_ballots(task: Sequence[int], image: Sequence[int], annotator: Sequence[str],
                   selected: Sequence[Sequence[int]], objects: Mapping[int, Sequence[int]],
                   gold: Sequence[bool] | None = None, suspended: set[str] | frozenset[str] = frozenset()) -> VoteTable:
    """The ballot expansion: submission s (``task[s]``, ``image[s]``, ``annotator[s]``, its ``selected``
    objects) votes 1 on each selected and 0 on each other of its image's selectable ``objects``.

    ``gold[s]``: the submission is on a gold item; ``suspended``: the annotators whose votes do not count.
    """
    offered = [objects.get(i, ()) for i in image]
    chosen = [set(s) for s in selected]
    votes = (a in c for c, anns in zip(chosen, offered, strict=True) for a in anns)
    return _from_ballots(task, image, annotator, offered, votes, gold, suspended)


def _from_ballots(task: Sequence[int], image: Sequence[int], annotator: Sequence[str],
                  objects: Sequence[Collection[int]], votes: Iterable[int | bool], gold: Sequence[bool] | None = None,
                  suspended: Collection[str] = ()) -> VoteTable:
    """The table of ballots b (``task[b]``, ``image[b]``, ``annotator[b]``) voting on ``objects[b]``, the
    votes one after the other in ``votes``."""
    size = np.fromiter(map(len, objects), np.int64, len(objects))
    total = int(size.sum())
    first_seen: dict[str, int] = {}  # the annotators' codes in order of first appearance (as pd.factorize's)
    codes = [first_seen.setdefault(name, len(first_seen)) for name in annotator]
    names = list(first_seen)
    flags = np.zeros(len(size), dtype=bool) if gold is None else np.asarray(gold, dtype=bool)
    per_vote = [np.repeat(np.asarray(column, dtype=np.int64), size) for column in (task, image, codes)]
    return VoteTable(per_vote[0], per_vote[1], np.fromiter(chain.from_iterable(objects), np.int64, total), per_vote[2],
                     np.fromiter(votes, np.int8, total), tuple(str(n) for n in names), np.repeat(flags, size),
                     np.array([n in suspended for n in names], dtype=bool))


def pair_agreement(n: np.ndarray | int, k: np.ndarray | int) -> np.ndarray:
    """Probability that two distinct annotators of an object agree, (k(k−1)+(n−k)(n−k−1))/(n(n−1)).

    ``n`` votes of which ``k`` say yes; NaN where ``n`` < 2. Works on arrays and on scalars.
    """
    n = np.asarray(n, dtype=np.float64)
    k = np.asarray(k, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n >= 2, (k * (k - 1) + (n - k) * (n - k - 1)) / (n * (n - 1)), np.nan)


def consistency(yes: np.ndarray, total: np.ndarray) -> float:
    """Annotation consistency (Table 1): :func:`pair_agreement` averaged over items with ≥ 2 votes; NaN if none."""
    two = np.asarray(total) >= 2
    return float(pair_agreement(np.asarray(total)[two], np.asarray(yes)[two]).mean()) if two.any() else np.nan


def majority(yes: np.ndarray, total: np.ndarray, min_votes: int | None = None, k: int | None = None) -> np.ndarray:
    """The majority rule per object, 0/1 (int8): ``yes`` of ``total`` votes reach ``min_votes`` (default:
    more than half; a tie is not a majority).

    With ``k`` (the planned annotators per item), an object voted on by n > k annotators needs one
    more vote for every two beyond k (rounded up): ≥3 of 5 stays a strict majority of 6, 7, 8 or 9.
    """
    if min_votes is None:
        return (2 * yes > total).astype(np.int8)
    needed = min_votes + (0 if k is None else (np.maximum(total - k, 0) + 1) // 2)
    return (yes >= needed).astype(np.int8)


def least_agreed_share(table: VoteTable) -> float:
    """The majority share of the least-agreed item: min over items of max(k, n−k)/n; 1.0 without votes."""
    yes, total = table.counts()
    return float((np.maximum(yes, total - yes) / total).min()) if table.n_items else 1.0


def nested(keys: np.ndarray, values: np.ndarray) -> dict[int, dict[int, dict[int, float]]]:
    """``{task: {image_id: {ann_id: value}}}`` from item keys and one value per item, for writing a file."""
    out: dict[int, dict[int, dict[int, float]]] = {}
    for (task, image_id, ann_id), value in zip(keys.tolist(), values.tolist(), strict=True):
        out.setdefault(task, {}).setdefault(image_id, {})[ann_id] = value
    return out
