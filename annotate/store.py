"""The campaign store: users, job leases, submissions and progress, shared by the web app, CLI and demo.

Rules kept here, whatever calls them: an item never gets more than K annotators (done + leased);
a submission is one transaction, idempotent per (annotator, item), and names only selectable objects
of the item's image; an annotator only ever sees their own votes.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import orjson
from sqlalchemy import Connection, Engine, TextClause, text
from sqlalchemy.exc import IntegrityError
from werkzeug.security import check_password_hash, generate_password_hash

from cocotasks.annotate import db
from cocotasks.annotate.importer import apply_import, plan_import
from cocotasks.catalogue import Catalogue
from cocotasks.categories import category_by_id
from cocotasks.errors import CocoTasksError

ROLES = ("annotator", "admin")
DEFAULT_LEASE_SECONDS = 15 * 60
CANDIDATES_PER_TRY = 8
LOCKED_RETRY_SECONDS = 0.002
USER_CACHE_SECONDS = 10.0
UNUSABLE_PASSWORD = "!"  # never matches a hash: users made for simulations cannot log in


@functools.lru_cache(maxsize=256)
def sql(statement: str) -> TextClause:
    """A parsed SQL statement, made once per text (parsing bind parameters costs on every request)."""
    return text(statement)


@functools.cache
def _decoy_hash() -> str:
    return generate_password_hash("decoy password of no user")


class SubmitError(Exception):
    """A submission refused; ``status`` is the HTTP status the web app answers with."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


@dataclass(frozen=True)
class User:
    """A campaign user."""

    id: int
    name: str
    role: str

    @property
    def is_admin(self) -> bool:
        """Whether the user may see the admin pages."""
        return self.role == "admin"


class Store:
    """The campaign database behind one engine; every method is one transaction."""

    def __init__(self, engine: Engine, lease_seconds: float = DEFAULT_LEASE_SECONDS) -> None:
        """Wrap an engine whose database holds the schema (see :meth:`open` and :meth:`create`)."""
        self.engine = engine
        self.lease_seconds = lease_seconds
        self._users: dict[int, tuple[float, User | None]] = {}
        with db.read_tx(engine) as conn:
            k = db.setting(conn, "annotators_per_item", str(db.DEFAULT_ANNOTATORS_PER_ITEM))
        self.annotators_per_item = int(k)  # K: how many annotators each (task, image) item gets

    @classmethod
    def open(cls, url: str, lease_seconds: float = DEFAULT_LEASE_SECONDS) -> Store:
        """Open the campaign at ``url`` (an SQLAlchemy URL or an SQLite file path) made by ``init``."""
        engine = db.make_engine(url)
        db.check_schema(engine)
        return cls(engine, lease_seconds)

    @classmethod
    def create(cls, url: str, annotators_per_item: int = db.DEFAULT_ANNOTATORS_PER_ITEM) -> Store:
        """Create (or upgrade) the campaign schema at ``url`` and open it."""
        if annotators_per_item < 1:
            raise CocoTasksError(f"--annotators-per-item must be at least 1, got {annotators_per_item}")
        engine = db.make_engine(url)
        db.init_schema(engine, annotators_per_item)
        return cls(engine)

    def close(self) -> None:
        """Release the engine's connections."""
        self.engine.dispose()

    # -- import -------------------------------------------------------------------------------

    def import_campaign(
        self,
        instances: Iterable[str | Path],
        lists_dir: str | Path,
        images_dir: str | Path,
        tasks: list[int] | None = None,
        catalogue: Catalogue | None = None,
        progress: bool = True,
    ) -> dict[str, int]:
        """Import images, objects and items from instances files, image lists and an image folder."""
        plan = plan_import(instances, lists_dir, images_dir, tasks=tasks, catalogue=catalogue, progress=progress)
        return apply_import(self.engine, plan)

    # -- users --------------------------------------------------------------------------------

    def add_user(self, name: str, role: str = "annotator", password: str | None = None) -> User:
        """Add a user; the password is stored hashed (``None``: a user that cannot log in)."""
        name = name.strip()
        if not name or len(name) > 120:
            raise CocoTasksError("user name must be 1 to 120 characters")
        if role not in ROLES:
            raise CocoTasksError(f"role must be one of {', '.join(ROLES)}, got {role!r}")
        if password is not None and len(password) < 8:
            raise CocoTasksError("password must be at least 8 characters")
        hashed = UNUSABLE_PASSWORD if password is None else generate_password_hash(password)
        try:
            with db.write_tx(self.engine) as conn:
                user_id = conn.execute(
                    sql(
                        "INSERT INTO users (name, role, password_hash, created_at) VALUES (:n, :r, :h, :t) RETURNING id"
                    ),
                    {"n": name, "r": role, "h": hashed, "t": time.time()},
                ).scalar_one()
        except IntegrityError:
            raise CocoTasksError(f"user {name!r} already exists") from None
        return User(user_id, name, role)

    def add_annotators(self, count: int, prefix: str = "annotator") -> list[User]:
        """Add ``count`` simulated annotators (``prefix1``, ``prefix2``, ...) without passwords."""
        return [self.add_user(f"{prefix}{n}", "annotator") for n in range(1, count + 1)]

    def users(self) -> list[dict]:
        """Every user with role and number of submissions."""
        with db.read_tx(self.engine) as conn:
            rows = conn.execute(
                sql(
                    "SELECT u.id, u.name, u.role, COUNT(s.id) AS submitted FROM users u "
                    "LEFT JOIN submissions s ON s.user_id = u.id GROUP BY u.id, u.name, u.role ORDER BY u.name"
                )
            ).mappings()
            return [dict(r) for r in rows]

    def authenticate(self, name: str, password: str) -> User | None:
        """The user when ``password`` matches, else None."""
        with db.read_tx(self.engine) as conn:
            row = conn.execute(
                sql("SELECT id, name, role, password_hash FROM users WHERE name = :n"), {"n": name}
            ).first()
        if row is None or row.password_hash == UNUSABLE_PASSWORD:
            check_password_hash(_decoy_hash(), password)  # as slow as a real check: names cannot be probed
            return None
        return User(row.id, row.name, row.role) if check_password_hash(row.password_hash, password) else None

    def user(self, user_id: int) -> User | None:
        """The user with this id, or None (looked up at most every ``USER_CACHE_SECONDS`` per process)."""
        cached = self._users.get(user_id)
        if cached is not None and cached[0] > time.monotonic():
            return cached[1]
        with db.read_tx(self.engine) as conn:
            row = conn.execute(sql("SELECT id, name, role FROM users WHERE id = :i"), {"i": user_id}).first()
        user = None if row is None else User(row.id, row.name, row.role)
        self._users[user_id] = (time.monotonic() + USER_CACHE_SECONDS, user)
        return user

    def user_by_name(self, name: str) -> User:
        """The user with this name (an error when there is none)."""
        with db.read_tx(self.engine) as conn:
            row = conn.execute(sql("SELECT id, name, role FROM users WHERE name = :n"), {"n": name}).first()
        if row is None:
            raise CocoTasksError(f"no user named {name!r}")
        return User(row.id, row.name, row.role)

    # -- jobs ---------------------------------------------------------------------------------

    def next_job(self, user_id: int, now: float | None = None) -> dict | None:
        """Lease the next (task, image) for this annotator and return it as a job (None: nothing left).

        An annotator keeps one lease at a time: asking again returns the same job with a renewed
        lease. New jobs go to the unfinished items nearest completion (done + leased, below K) that
        the annotator has not done.
        """
        now = time.time() if now is None else now
        with db.write_tx(self.engine) as conn:
            conn.execute(sql("DELETE FROM leases WHERE expires_at <= :now"), {"now": now})
            renewed = conn.execute(
                sql("UPDATE leases SET expires_at = :e WHERE user_id = :u RETURNING item_id"),
                {"e": now + self.lease_seconds, "u": user_id},
            ).scalar()
            item_id = renewed if renewed is not None else self._claim(conn, user_id, now)
        if item_id is None:
            return None
        with db.read_tx(self.engine) as conn:  # what a job shows never changes: read it outside the lock
            return self._job(conn, user_id, item_id)

    def _claim(self, conn: Connection, user_id: int, now: float) -> int | None:
        """Lease the best candidate item (see :meth:`_candidates`).

        On PostgreSQL, a candidate locked by another transaction is passed over for the next one;
        only when every open item was passed over does the claim wait briefly and look again.
        Candidates found full under their lock are dropped.
        """
        k = self.annotators_per_item
        postgres = db.is_postgres(self.engine)
        passed: set[int] = set()  # locked by others (PostgreSQL) or found full
        locked = False
        while True:
            candidates = [
                c for c in self._candidates(conn, user_id, k, CANDIDATES_PER_TRY + len(passed)) if c not in passed
            ]
            if not candidates:
                if not locked:
                    return None
                time.sleep(LOCKED_RETRY_SECONDS)
                passed, locked = set(), False
                continue
            for item_id in candidates:
                if postgres:
                    passed.add(item_id)
                    if not self._lock_item(conn, item_id, skip_locked=True):
                        locked = True
                        continue
                    if not self._has_room(conn, item_id, user_id, k, now):
                        continue
                conn.execute(
                    sql("INSERT INTO leases (item_id, user_id, expires_at) VALUES (:i, :u, :e)"),
                    {"i": item_id, "u": user_id, "e": now + self.lease_seconds},
                )
                return item_id

    @staticmethod
    def _candidates(conn: Connection, user_id: int, k: int, limit: int) -> list[int]:
        """Items open to this user, the most loaded (done + leased, below K) first, then by id.

        Two index-friendly steps instead of one scan of every item: the few started items (some
        votes or a lease) are ranked by load; untouched items, all at load 0, follow in id order.
        """
        started = list(
            conn.execute(
                sql(
                    "SELECT i.id FROM items i "
                    "LEFT JOIN (SELECT item_id, COUNT(*) AS n FROM leases GROUP BY item_id) l ON l.item_id = i.id "
                    "WHERE i.id IN (SELECT id FROM items WHERE done_count > 0 AND done_count < :k "
                    "UNION SELECT item_id FROM leases) "
                    "AND i.done_count + COALESCE(l.n, 0) < :k "
                    "AND NOT EXISTS (SELECT 1 FROM submissions s WHERE s.item_id = i.id AND s.user_id = :u) "
                    "ORDER BY i.done_count + COALESCE(l.n, 0) DESC, i.id LIMIT :limit"
                ),
                {"k": k, "u": user_id, "limit": limit},
            ).scalars()
        )
        if len(started) < limit:
            started += conn.execute(
                sql(
                    "SELECT i.id FROM items i WHERE i.done_count = 0 "
                    "AND NOT EXISTS (SELECT 1 FROM leases l WHERE l.item_id = i.id) "
                    "ORDER BY i.id LIMIT :limit"
                ),
                {"limit": limit - len(started)},
            ).scalars()
        return started

    def _lock_item(self, conn: Connection, item_id: int, skip_locked: bool) -> bool:
        """Lock the item's row on PostgreSQL (SQLite's write transaction is already exclusive)."""
        if not db.is_postgres(self.engine):
            return True
        suffix = " FOR UPDATE SKIP LOCKED" if skip_locked else " FOR UPDATE"
        return conn.execute(sql("SELECT id FROM items WHERE id = :i" + suffix), {"i": item_id}).first() is not None

    @staticmethod
    def _has_room(conn: Connection, item_id: int, user_id: int, k: int, now: float) -> bool:
        """Re-count under the item's row lock (PostgreSQL): below K, and neither done nor leased by this user.

        SQLite needs no re-count: its write transaction is exclusive, so the candidate query was exact.
        """
        row = conn.execute(
            sql(
                "SELECT i.done_count, "
                "(SELECT COUNT(*) FROM leases l WHERE l.item_id = i.id AND l.expires_at > :now) AS leased, "
                "(SELECT COUNT(*) FROM submissions s WHERE s.item_id = i.id AND s.user_id = :u) AS mine "
                "FROM items i WHERE i.id = :i"
            ),
            {"i": item_id, "u": user_id, "now": now},
        ).one()
        return row.mine == 0 and row.done_count + row.leased < k

    def job(self, user: User, task: int, image_id: int) -> dict | None:
        """The job of (task, image) for this user, if it is theirs (leased or done) or the user is an admin."""
        with db.read_tx(self.engine) as conn:
            item_id = conn.execute(
                sql("SELECT id FROM items WHERE task = :t AND image_id = :i"), {"t": task, "i": image_id}
            ).scalar()
            if item_id is None:
                return None
            if not user.is_admin and not self._is_theirs(conn, user.id, item_id):
                return None
            return self._job(conn, user.id, item_id)

    @staticmethod
    def _is_theirs(conn: Connection, user_id: int, item_id: int) -> bool:
        return (
            conn.execute(
                sql(
                    "SELECT 1 FROM submissions WHERE user_id = :u AND item_id = :i "
                    "UNION ALL SELECT 1 FROM leases WHERE user_id = :u AND item_id = :i"
                ),
                {"u": user_id, "i": item_id},
            ).first()
            is not None
        )

    def may_see_image(self, user: User, image_id: int) -> bool:
        """Whether the user may load this image: an admin, or one of their leased or done items shows it."""
        if user.is_admin:
            return True
        with db.read_tx(self.engine) as conn:
            row = conn.execute(
                sql(
                    "SELECT 1 FROM items i WHERE i.image_id = :img AND ("
                    "EXISTS (SELECT 1 FROM submissions s WHERE s.item_id = i.id AND s.user_id = :u) OR "
                    "EXISTS (SELECT 1 FROM leases l WHERE l.item_id = i.id AND l.user_id = :u))"
                ),
                {"img": image_id, "u": user.id},
            ).first()
        return row is not None

    def image_path(self, image_id: int) -> Path | None:
        """Where the image file of ``image_id`` lies."""
        with db.read_tx(self.engine) as conn:
            path = conn.execute(sql("SELECT path FROM images WHERE id = :i"), {"i": image_id}).scalar()
        return None if path is None else Path(path)

    def _job(self, conn: Connection, user_id: int, item_id: int) -> dict:
        item = conn.execute(
            sql(
                "SELECT i.task, i.image_id, t.name, t.prompt, im.width, im.height FROM items i "
                "JOIN tasks t ON t.number = i.task JOIN images im ON im.id = i.image_id WHERE i.id = :i"
            ),
            {"i": item_id},
        ).one()
        names = category_by_id()
        objects = [
            {
                "id": o.id,
                "category": names.get(o.category_id, {"name": f"class {o.category_id}"})["name"],
                "supercategory": names.get(o.category_id, {}).get("supercategory"),
                "crowd": bool(o.iscrowd),
                "polygons": orjson.loads(o.polygons),
            }
            for o in conn.execute(
                sql("SELECT id, category_id, iscrowd, polygons FROM objects WHERE image_id = :i ORDER BY id"),
                {"i": item.image_id},
            )
        ]
        mine = conn.execute(
            sql("SELECT selected, none_suitable FROM submissions WHERE user_id = :u AND item_id = :i"),
            {"u": user_id, "i": item_id},
        ).first()
        return {
            "task": {"number": item.task, "name": item.name, "prompt": item.prompt},
            "image": {"id": item.image_id, "width": item.width, "height": item.height},
            "objects": objects,
            "submitted": None
            if mine is None
            else {"selected": orjson.loads(mine.selected), "none": bool(mine.none_suitable)},
            "progress": self._progress_of(conn, user_id),
        }

    def _progress_of(self, conn: Connection, user_id: int) -> dict:
        row = conn.execute(
            sql(
                "SELECT (SELECT COUNT(*) FROM submissions WHERE user_id = :u) AS done, "
                "(SELECT COUNT(*) FROM items WHERE done_count < :k) - "
                "(SELECT COUNT(*) FROM submissions s JOIN items i ON i.id = s.item_id "
                "WHERE s.user_id = :u AND i.done_count < :k) AS remaining"
            ),
            {"k": self.annotators_per_item, "u": user_id},
        ).one()
        return {"done": row.done, "remaining": row.remaining}

    def progress_of(self, user_id: int) -> dict:
        """This annotator's count of finished jobs and of items still open to them."""
        with db.read_tx(self.engine) as conn:
            return self._progress_of(conn, user_id)

    # -- submissions --------------------------------------------------------------------------

    def submit(
        self,
        user_id: int,
        task: int,
        image_id: int,
        selected: Sequence[int],
        none_suitable: bool,
        now: float | None = None,
    ) -> dict:
        """Record (or replace) this annotator's choice for (task, image) in one transaction.

        Returns ``{"task", "image_id", "selected", "none"}``, the same for a repeated identical
        submission. Raises :class:`SubmitError` (400 bad choice, 404 no such item, 409 item full).
        """
        chosen = check_choice(selected, none_suitable)
        now = time.time() if now is None else now
        with db.read_tx(self.engine) as conn:  # items and objects never change: check outside the write lock
            item_id = self._checked_item(conn, task, image_id, chosen)
        try:
            with db.write_tx(self.engine) as conn:
                self._record(conn, user_id, item_id, task, image_id, chosen, none_suitable, now)
        except IntegrityError:  # a concurrent twin of this very submission won the race: compare with it
            with db.write_tx(self.engine) as conn:
                self._record(conn, user_id, item_id, task, image_id, chosen, none_suitable, now)
        return {"task": task, "image_id": image_id, "selected": chosen, "none": none_suitable}

    def submit_many(
        self, user_id: int, choices: Iterable[tuple[int, int, Sequence[int]]], now: float | None = None
    ) -> int:
        """Submit many (task, image, selected) choices of one annotator in one transaction (empty: none suitable).

        The same checks as :meth:`submit` apply to every choice; one bad choice writes nothing.
        """
        now = time.time() if now is None else now
        count = 0
        with db.write_tx(self.engine) as conn:
            item_ids = {(t, i): n for n, t, i in conn.execute(sql("SELECT id, task, image_id FROM items"))}
            selectable: dict[int, set[int]] = {}
            for ann_id, image_id in conn.execute(sql("SELECT id, image_id FROM objects WHERE iscrowd = 0")):
                selectable.setdefault(image_id, set()).add(ann_id)
            for task, image_id, selected in choices:
                chosen = check_choice(list(selected), not selected)
                item_id = item_ids.get((task, image_id))
                if item_id is None:
                    raise SubmitError(404, f"no item for task {task} and image {image_id}")
                _check_objects(chosen, selectable.get(image_id, set()), image_id)
                self._record(conn, user_id, item_id, task, image_id, chosen, not chosen, now)
                count += 1
        return count

    @staticmethod
    def _checked_item(conn: Connection, task: int, image_id: int, chosen: list[int]) -> int:
        """The item of (task, image), after checking that every chosen id is a selectable object of its image."""
        item_id = conn.execute(
            sql("SELECT id FROM items WHERE task = :t AND image_id = :i"), {"t": task, "i": image_id}
        ).scalar()
        if item_id is None:
            raise SubmitError(404, f"no item for task {task} and image {image_id}")
        if chosen:
            selectable = set(
                conn.execute(
                    sql("SELECT id FROM objects WHERE image_id = :i AND iscrowd = 0"), {"i": image_id}
                ).scalars()
            )
            _check_objects(chosen, selectable, image_id)
        return item_id

    def _record(
        self,
        conn: Connection,
        user_id: int,
        item_id: int,
        task: int,
        image_id: int,
        chosen: list[int],
        none_suitable: bool,
        now: float,
    ) -> None:
        """Insert, replace or confirm the submission, under the item's lock; K is never exceeded."""
        self._lock_item(conn, item_id, skip_locked=False)
        encoded = orjson.dumps(chosen).decode()
        row = conn.execute(
            sql(
                "SELECT i.done_count, s.id AS submission, s.selected, s.none_suitable, "
                "(SELECT COUNT(*) FROM leases l "
                "WHERE l.item_id = i.id AND l.user_id = :u AND l.expires_at > :now) AS mine, "
                "(SELECT COUNT(*) FROM leases l "
                "WHERE l.item_id = i.id AND l.user_id <> :u AND l.expires_at > :now) AS others, "
                "(SELECT COUNT(*) FROM leases l WHERE l.item_id = i.id AND l.user_id = :u) AS held "
                "FROM items i LEFT JOIN submissions s ON s.item_id = i.id AND s.user_id = :u WHERE i.id = :i"
            ),
            {"i": item_id, "u": user_id, "now": now},
        ).one()
        if row.submission is not None:
            if row.selected != encoded or bool(row.none_suitable) != none_suitable:
                conn.execute(
                    sql("UPDATE submissions SET selected = :s, none_suitable = :n, updated_at = :t WHERE id = :id"),
                    {"s": encoded, "n": int(none_suitable), "t": now, "id": row.submission},
                )
            return
        k = self.annotators_per_item
        if not row.mine and row.done_count + row.others >= k:
            raise SubmitError(409, f"task {task} image {image_id} already has its {k} annotators")
        conn.execute(
            sql(
                "INSERT INTO submissions (item_id, user_id, selected, none_suitable, created_at, updated_at) "
                "VALUES (:i, :u, :s, :n, :t, :t)"
            ),
            {"i": item_id, "u": user_id, "s": encoded, "n": int(none_suitable), "t": now},
        )
        conn.execute(sql("UPDATE items SET done_count = done_count + 1 WHERE id = :i"), {"i": item_id})
        if row.held:
            conn.execute(sql("DELETE FROM leases WHERE item_id = :i AND user_id = :u"), {"i": item_id, "u": user_id})

    def my_submissions(self, user_id: int) -> list[dict]:
        """This annotator's finished jobs, newest first (their own choices only)."""
        with db.read_tx(self.engine) as conn:
            rows = conn.execute(
                sql(
                    "SELECT i.task, i.image_id, t.name, s.selected, s.none_suitable, s.updated_at FROM submissions s "
                    "JOIN items i ON i.id = s.item_id JOIN tasks t ON t.number = i.task "
                    "WHERE s.user_id = :u ORDER BY s.updated_at DESC, s.id DESC"
                ),
                {"u": user_id},
            )
            return [
                {
                    "task": r.task,
                    "task_name": r.name,
                    "image_id": r.image_id,
                    "selected": orjson.loads(r.selected),
                    "none": bool(r.none_suitable),
                    "updated_at": r.updated_at,
                }
                for r in rows
            ]

    def audit(self) -> CampaignAudit:
        """What an integrity check compares: votes per item, open leases, every stored choice."""
        with db.read_tx(self.engine) as conn:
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
        return CampaignAudit(
            [(done, stored) for done, stored in per_item], leases,
            sorted((name, task, image, orjson.loads(selected)) for name, task, image, selected in choices),
        )


@dataclass
class CampaignAudit:
    """Per item (finished count, stored submissions); open leases; sorted (annotator, task, image, chosen)."""

    votes_per_item: list[tuple[int, int]]
    leases: int
    choices: list[tuple[str, int, int, list[int]]]


def _check_objects(chosen: list[int], selectable: set[int], image_id: int) -> None:
    foreign = [a for a in chosen if a not in selectable]
    if foreign:
        raise SubmitError(400, f"objects {foreign} are not selectable objects of image {image_id}")


def check_choice(selected: object, none_suitable: object) -> list[int]:
    """Check the shape of a choice: a list of integer ids, or an empty list with an explicit "none suitable"."""
    if not isinstance(selected, list | tuple) or not all(
        isinstance(a, int) and not isinstance(a, bool) for a in selected
    ):
        raise SubmitError(400, "selected must be a list of integer object ids")
    if not isinstance(none_suitable, bool):
        raise SubmitError(400, "none must be true or false")
    chosen = sorted(set(selected))
    if none_suitable and chosen:
        raise SubmitError(400, "'none suitable' cannot come with selected objects")
    if not none_suitable and not chosen:
        raise SubmitError(400, "nothing selected: choose objects or say 'none suitable'")
    return chosen
