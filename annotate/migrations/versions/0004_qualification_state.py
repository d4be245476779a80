"""Each user's qualification before live work: its state (NULL while in progress) and score.

Revision ID: 0004
Revises: 0003
"""

import sqlalchemy as sa
from alembic import op

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("users") as batch:
        batch.add_column(sa.Column("qualification", sa.String(16), nullable=True))
        batch.add_column(sa.Column("qualification_score", sa.Float, nullable=True))
