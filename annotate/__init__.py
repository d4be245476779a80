"""The annotation web app: campaigns, annotator and admin pages, majority vote and export.

Python API (what the web app and the CLI use, for simulations such as ``cocotasks demo``)::

    from cocotasks.annotate import Store, export_campaign

    store = Store.create("campaign.db")                     # or "postgresql://user@host/db"
    store.import_campaign([instances_train, instances_val], lists_dir, images_dir)
    annotators = store.add_annotators(5)                    # users annotator1..5, no passwords
    store.submit(annotators[0].id, task, image_id, [ann_id, ...], none_suitable=False)
    store.submit_many(annotators[0].id, [(task, image_id, [ann_id, ...]), ...])   # one transaction
    export_campaign(store, "dataset/annotations", min_votes=3, votes_dir="dataset")
    # task files in dataset/annotations; votes_{split}.json, soft_labels_{split}.json, completion.csv in dataset

Submissions go through the same checks as the HTTP submit (objects of the image, not crowds, at
most K annotators per item).

Rooms: ``db`` (engines, transactions) and ``schema`` (the SQL schema, settings), ``open_items`` (the stored
count of open items); the store's parts ``accounts``, ``sessions``, ``throttle``, ``queue`` (leases),
``submissions``, ``audit``, joined in ``store``, with ``import_cache`` (imported rows each process keeps);
``importer`` and ``cocotasks.overlays`` (campaign import), ``gold``, ``redundancy``, ``suspension``; ``export``
(the vote table, majority, votes files) and ``quality``; the web app ``app`` (factory), ``context`` (the
request's store, user and connection), ``request_checks`` (session and CSRF checks, error answers), the
blueprints ``auth``, ``views`` (with ``job_json``, the job the page draws) and ``admin``; ``serve``
(gunicorn) and ``cli``.
"""

from __future__ import annotations

from cocotasks.annotate.accounts import User
from cocotasks.annotate.export import export_campaign
from cocotasks.annotate.store import Store
from cocotasks.annotate.submissions import SubmitError

__all__ = ["Store", "SubmitError", "User", "export_campaign"]
