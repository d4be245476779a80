"""Stored counts that the hot path reads instead of scanning a table: the campaign's open items.

``open_items`` is the number of campaign items (not gold) still below their K + extra votes. Every
write that changes it adjusts it in the same transaction (a new vote closing an item, adaptive
redundancy reopening one, a suspension recount, an import), and ``init`` recounts it.
"""

from __future__ import annotations

from sqlalchemy import Connection

from cocotasks.annotate.db import run, scalar

OPEN_ITEMS = "open_items"


def open_item_filter(table: str = "") -> str:
    """The condition that a campaign item is open, K bound as ``:k``, on the columns of ``table`` (an alias
    or name; none: unqualified), in the form ``ix_items_started`` is keyed on (``done_count - extra``)."""
    column = f"{table}." if table else ""
    return f"{column}done_count - {column}extra < :k AND {column}split <> 'gold'"


OPEN_ITEM_FILTER = open_item_filter()


def add_open_items(conn: Connection, delta: int) -> None:
    """Add ``delta`` (negative: closed items) to the stored count of open items."""
    if delta:
        run(conn, "UPDATE counters SET value = value + :d WHERE name = :n", {"d": delta, "n": OPEN_ITEMS})


def recount_open_items(conn: Connection, k: int) -> int:
    """Count the open items afresh (a full scan, for ``init``) and store the count; returns it."""
    count = scalar(conn, f"SELECT COUNT(*) FROM items WHERE {OPEN_ITEM_FILTER}", {"k": k})
    if not run(conn, "UPDATE counters SET value = :v WHERE name = :n", {"v": count, "n": OPEN_ITEMS}):
        run(conn, "INSERT INTO counters (name, value) VALUES (:n, :v)", {"n": OPEN_ITEMS, "v": count})
    return count


def stored_open_items(conn: Connection) -> int:
    """The stored count of open items."""
    return scalar(conn, "SELECT value FROM counters WHERE name = :n", {"n": OPEN_ITEMS})
