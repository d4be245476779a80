"""The one call annotate still makes on nested votes: a task's consistency (until ``annotate/export.py`` moves to
:class:`cocotasks.vote_table.VoteTable`; issue 23)."""

from __future__ import annotations

import math

from cocotasks.io.votes import TaskVotes
from cocotasks.vote_table import VoteTable, consistency


def task_agreement(task_votes: TaskVotes) -> float | None:
    """:func:`cocotasks.vote_table.consistency` of one task's votes ``{image_id: {annotator: {ann_id: 0|1}}}``;
    None when no object has two votes."""
    value = consistency(*VoteTable.from_votes({0: dict(task_votes)}).counts())
    return None if math.isnan(value) else value
