"""The annotation web app: campaigns, annotator and admin pages, majority vote and export.

Python API (what the web app and the CLI use, for simulations such as ``cocotasks demo``)::

    from cocotasks.annotate import Campaign, add_annotators, export_campaign, import_campaign, submit, submit_many

    campaign = Campaign.create("campaign.db")               # or "postgresql://user@host/db"
    import_campaign(campaign.engine, [instances_train, instances_val], lists_dir, images_dir)
    annotators = add_annotators(campaign.engine, 5)         # users annotator1..5, no passwords
    submit(campaign, annotators[0].id, task, image_id, [ann_id, ...], none_suitable=False)  # needs a lease
    submit_many(campaign, annotators[0].id, [(task, image_id, [ann_id, ...]), ...])  # one transaction
    export_campaign(campaign, "dataset/annotations", min_votes=3, votes_dir="dataset")
    # task files in dataset/annotations; votes_{split}.json, soft_labels_{split}.json, completion.csv in dataset

Submissions go through the same checks as the HTTP submit (objects of the image, not crowds, at
most K annotators per item).

Rooms, plain functions over a connection or an engine: ``db`` (engines, transactions, settings) and ``schema``
(the tables, migrations, the open-items count); ``campaign`` (the engine with K, lease and session times);
``accounts``, ``sessions``, ``throttle``, ``queue`` (leases, gold), ``submissions`` (votes, open items, adaptive
redundancy), ``audit``, with ``import_cache`` (imported rows each process keeps); ``importer`` and
``cocotasks.overlays`` (campaign import), ``gold_import``, ``suspension``; ``export`` (the vote table, majority,
votes files) and ``campaign_quality``; the web app ``app`` (factory), ``request`` (the request's campaign, user,
connection, session and CSRF checks, error answers), the blueprints ``auth``, ``views`` (with the job the page
draws) and ``admin``; ``serve`` (gunicorn) and ``annotate_cli``.
"""

from __future__ import annotations

from cocotasks.annotate.accounts import User, add_annotators, add_user
from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.export import export_campaign
from cocotasks.annotate.importer import import_campaign
from cocotasks.annotate.submissions import SubmitError, submit, submit_many

__all__ = ["Campaign", "SubmitError", "User", "add_annotators", "add_user", "export_campaign", "import_campaign",
           "submit", "submit_many"]
