"""Qualification before live work in the campaign (``init --qualification N --qualification-pass P``): the
settings and the admin's letting in. Serving the gold jobs (:func:`~cocotasks.annotate.queue.claim_first_job`)
and scoring them (:func:`~cocotasks.annotate.submissions.settle_qualification`) are on the request path, so
they live in the modules of that path (see :mod:`.queue`); the states shown are
:func:`~cocotasks.annotate.campaign_quality.qualification_states`.

The admin lets anyone in (*admitted*: ``annotate admit NAME`` or the admin page), and their votes count from
then on. Turning qualification on in a running campaign (init again) makes every annotator without a state
qualify before their next live job.
"""

from __future__ import annotations

from sqlalchemy import Engine

from cocotasks.annotate.db import qualification_rule, run, scalar, set_given, write_tx
from cocotasks.annotate.schema import HELD_OUT
from cocotasks.annotate.submissions import recount_items_of
from cocotasks.io.errors import CocoTasksError
from cocotasks.qualification import ADMITTED, QualificationRule


def set_qualification(engine: Engine, jobs: int | None, pass_score: float | None) -> QualificationRule | None:
    """Store N (0: off) and P where given (P unset: :data:`~cocotasks.annotate.db.DEFAULT_PASS_SCORE`);
    returns the rule in force."""
    if jobs is not None and jobs < 0:
        raise CocoTasksError(f"--qualification must be 0 (off) or more gold jobs, got {jobs}")
    if pass_score is not None and not 0 <= pass_score <= 1:
        raise CocoTasksError(f"--qualification-pass must be between 0 and 1, got {pass_score}")
    with write_tx(engine) as conn:
        set_given(conn, qualification_jobs=jobs, qualification_pass=pass_score)
        return qualification_rule(conn)


def admit(engine: Engine, name: str) -> int:
    """Let the user ``name`` in whatever their qualification (``annotate admit``): they get live jobs and their
    votes count; returns how many items' vote counts changed."""
    with write_tx(engine) as conn:
        user_id = scalar(conn, "SELECT id FROM users WHERE name = :n", {"n": name})
        if user_id is None:
            raise CocoTasksError(f"no user named {name!r}")
        run(conn, "UPDATE users SET qualification = :a WHERE id = :u", {"a": ADMITTED, "u": user_id})
        let_in = run(conn, "UPDATE users SET suspended = 0 WHERE id = :u AND suspended = :h",
                     {"h": HELD_OUT, "u": user_id})
        return recount_items_of(conn, user_id) if let_in else 0
