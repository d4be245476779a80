"""Alembic's alembic_version table records the schema from here on: the settings' schema_version goes.

Revision ID: 0002
Revises: 0001
"""

from alembic import op

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.execute("DELETE FROM settings WHERE \"key\" = 'schema_version'")
