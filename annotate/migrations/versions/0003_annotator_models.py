"""The campaign's fitted annotator model, shared by every server process (stop when confident).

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
    op.create_table(
        "annotator_models",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("votes", sa.BigInteger, nullable=False),
        sa.Column("ballots", sa.BigInteger, nullable=False),
        sa.Column("fitted_at", sa.Float, nullable=False),
        sa.Column("model", sa.Text, nullable=False),
    )
