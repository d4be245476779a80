"""The schema of the last release before Alembic (its settings' schema_version 4), as it made it.

Revision ID: 0001
Revises:
"""

import sqlalchemy as sa
from alembic import op

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table("settings", sa.Column("key", sa.String(64), primary_key=True),
                    sa.Column("value", sa.Text, nullable=False))
    op.create_table(
        "users",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("name", sa.String(120), nullable=False, unique=True),
        sa.Column("role", sa.String(16), nullable=False),
        sa.Column("password_hash", sa.Text, nullable=False),
        sa.Column("created_at", sa.Float, nullable=False),
        sa.Column("suspended", sa.Integer, nullable=False, server_default="0"),
    )
    op.create_table("tasks", sa.Column("number", sa.Integer, primary_key=True, autoincrement=False),
                    sa.Column("name", sa.Text, nullable=False), sa.Column("prompt", sa.Text, nullable=False))
    op.create_table(
        "images",
        sa.Column("id", sa.Integer, primary_key=True, autoincrement=False),
        sa.Column("path", sa.Text, nullable=False),
        sa.Column("width", sa.Integer, nullable=False),
        sa.Column("height", sa.Integer, nullable=False),
        sa.Column("coco", sa.Text, nullable=False),
    )
    op.create_table(
        "objects",
        sa.Column("id", sa.BigInteger, primary_key=True, autoincrement=False),
        sa.Column("image_id", sa.Integer, sa.ForeignKey("images.id"), nullable=False),
        sa.Column("category_id", sa.Integer, nullable=False),
        sa.Column("iscrowd", sa.Integer, nullable=False),
        sa.Column("polygons", sa.Text, nullable=False),
        sa.Column("coco", sa.Text, nullable=False),
    )
    op.create_table(
        "items",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("task", sa.Integer, sa.ForeignKey("tasks.number"), nullable=False),
        sa.Column("image_id", sa.Integer, sa.ForeignKey("images.id"), nullable=False),
        sa.Column("split", sa.String(8), nullable=False),
        sa.Column("position", sa.Integer, nullable=False),
        sa.Column("done_count", sa.Integer, nullable=False),
        sa.Column("extra", sa.Integer, nullable=False, server_default="0"),
        sa.UniqueConstraint("task", "image_id", name="uq_items_task_image"),
    )
    op.create_table(
        "leases",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("item_id", sa.Integer, sa.ForeignKey("items.id"), nullable=False),
        sa.Column("user_id", sa.Integer, sa.ForeignKey("users.id"), nullable=False),
        sa.Column("expires_at", sa.Float, nullable=False),
        sa.UniqueConstraint("item_id", "user_id", name="uq_leases_item_user"),
    )
    op.create_table(
        "submissions",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("item_id", sa.Integer, sa.ForeignKey("items.id"), nullable=False),
        sa.Column("user_id", sa.Integer, sa.ForeignKey("users.id"), nullable=False),
        sa.Column("selected", sa.Text, nullable=False),
        sa.Column("none_suitable", sa.Integer, nullable=False),
        sa.Column("created_at", sa.Float, nullable=False),
        sa.Column("updated_at", sa.Float, nullable=False),
        sa.UniqueConstraint("user_id", "item_id", name="uq_submissions_user_item"),
    )
    op.create_table(
        "sessions",
        sa.Column("id", sa.String(64), primary_key=True),
        sa.Column("user_id", sa.Integer, sa.ForeignKey("users.id"), nullable=False),
        sa.Column("created_at", sa.Float, nullable=False),
        sa.Column("last_seen", sa.Float, nullable=False),
    )
    op.create_table(
        "login_failures",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("name", sa.String(120), nullable=False),
        sa.Column("address", sa.String(64), nullable=False),
        sa.Column("at", sa.Float, nullable=False),
    )
    op.create_table(
        "gold_answers",
        sa.Column("item_id", sa.Integer, sa.ForeignKey("items.id"), primary_key=True),
        sa.Column("ann_id", sa.BigInteger, sa.ForeignKey("objects.id"), primary_key=True),
        sa.Column("label", sa.Integer, nullable=False),
    )
    op.create_table("counters", sa.Column("name", sa.String(32), primary_key=True),
                    sa.Column("value", sa.BigInteger, nullable=False))
    for name, table, columns in (
        ("ix_objects_image_id", "objects", ["image_id"]),
        ("ix_items_done", "items", ["done_count", "id"]),
        ("ix_leases_item_id", "leases", ["item_id"]),
        ("ix_leases_user_id", "leases", ["user_id"]),
        ("ix_leases_expires_at", "leases", ["expires_at"]),
        ("ix_submissions_item_id", "submissions", ["item_id"]),
        ("ix_submissions_user_id", "submissions", ["user_id"]),
        ("ix_sessions_user_id", "sessions", ["user_id"]),
        ("ix_login_failures_name", "login_failures", ["name", "at"]),
        ("ix_login_failures_address", "login_failures", ["address", "at"]),
        ("ix_login_failures_at", "login_failures", ["at"]),
    ):
        op.create_index(name, table, columns)
    started = sa.text("done_count > 0")  # open started items: the key below K
    op.create_index("ix_items_started", "items", [sa.text("(done_count - extra)")], sqlite_where=started,
                    postgresql_where=started)
    bind = op.get_bind()
    if bind.dialect.name == "postgresql" and bind.dialect.server_version_info >= (14,):
        # statistics on ix_items_started's key, without which the planner guesses a third of the items in its range
        op.execute("CREATE STATISTICS IF NOT EXISTS st_items_started ON (done_count - extra) FROM items")
    op.execute("INSERT INTO settings (\"key\", value) VALUES ('schema_version', '4')")
