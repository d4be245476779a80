"""The campaign's integrity check: votes per item, open leases and every stored choice, read at once."""

from __future__ import annotations

from dataclasses import dataclass

import orjson
from sqlalchemy import Engine

from cocotasks.annotate.db import read_tx, scalar, sql, stored_annotators_per_item
from cocotasks.annotate.schema import OPEN_ITEM_FILTER, stored_open_items


@dataclass
class CampaignAudit:
    """Per item (finished count, stored submissions); open leases; sorted (annotator, task, image, chosen);
    the stored count of open items beside a fresh count (see :func:`~cocotasks.annotate.schema.recount_open_items`)."""

    votes_per_item: list[tuple[int, int]]
    leases: int
    choices: list[tuple[str, int, int, list[int]]]
    open_items: tuple[int, int]


def audit_campaign(engine: Engine) -> CampaignAudit:
    """What an integrity check compares, read in one snapshot."""
    with read_tx(engine) as conn:
        per_item = conn.execute(
            sql(
                "SELECT i.done_count, COUNT(s.id) FROM items i LEFT JOIN submissions s "
                "ON s.item_id = i.id GROUP BY i.id, i.done_count ORDER BY i.id"
            )
        ).all()
        choices = conn.execute(
            sql(
                "SELECT u.name, i.task, i.image_id, s.selected FROM submissions s "
                "JOIN items i ON i.id = s.item_id JOIN users u ON u.id = s.user_id"
            )
        ).all()
        leases = conn.execute(sql("SELECT COUNT(*) FROM leases")).scalar_one()
        k = stored_annotators_per_item(conn)
        counted = scalar(conn, f"SELECT COUNT(*) FROM items WHERE {OPEN_ITEM_FILTER}", {"k": k})
        stored_open = stored_open_items(conn)
    return CampaignAudit(
        [(done, stored) for done, stored in per_item],
        leases,
        sorted((name, task, image, orjson.loads(selected)) for name, task, image, selected in choices),
        (stored_open, counted),
    )
