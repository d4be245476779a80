"""Alembic's environment: the migrations run on the connection that ``schema.init_schema`` hands over."""

from alembic import context

from cocotasks.annotate.schema import metadata

context.configure(connection=context.config.attributes["connection"], target_metadata=metadata,
                  render_as_batch=True)
with context.begin_transaction():
    context.run_migrations()
