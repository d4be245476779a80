"""Each user's qualification before live work: its state (NULL while in progress) and score.

Revision ID: 0003
Revises: 0002
"""

import sqlalchemy as sa
from alembic import op

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("users") as batch:
        batch.add_column(sa.Column("qualification", sa.String(16), nullable=True))
        batch.add_column(sa.Column("qualification_score", sa.Float, nullable=True))
