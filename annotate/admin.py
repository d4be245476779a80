"""The admin pages: progress per task and annotator, live agreement, and the dataset export as a zip."""

from __future__ import annotations

import io
import math
import tempfile
import zipfile
from pathlib import Path

from flask import Blueprint, redirect, render_template, request, send_file, url_for

from cocotasks.aggregation import AGGREGATIONS
from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.campaign_quality import campaign_quality
from cocotasks.annotate.db import read_tx
from cocotasks.annotate.export import DEFAULT_MIN_VOTES, campaign_report, export_campaign
from cocotasks.annotate.qualification import admit
from cocotasks.annotate.request import admin_required, get_db
from cocotasks.annotate.submissions import campaign_votes
from cocotasks.io.errors import CocoTasksError
from cocotasks.quality import FLAG_RULE
from cocotasks.vote_table import VoteTable

bp = Blueprint("admin", __name__, url_prefix="/admin")


@bp.get("/")
@admin_required
def overview():
    """Progress per task and annotator, the pairwise agreement per task, and the annotators' quality."""
    return _overview_page(get_db())


def _overview_page(campaign: Campaign, error: str | None = None) -> str:
    """The admin page: progress, agreement and quality, with ``error`` (a refused export) above them.

    The campaign's votes are read once, for the agreement and the quality table alike.
    """
    with read_tx(campaign.engine) as conn:
        tables = campaign_votes(conn)
    return render_template("admin.html", report=campaign_report(campaign, tables), min_votes=DEFAULT_MIN_VOTES,
                           quality=quality_rows(campaign, tables), flag_rule=FLAG_RULE, error=error)


def quality_rows(campaign: Campaign, tables: dict[str, VoteTable]) -> list[dict]:
    """The quality table (``annotate quality``) of the campaign's votes as template rows; unknowns are None."""
    frame = campaign_quality(campaign.engine, tables=tables)
    return [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}
            for row in frame.to_dict("records")]


@bp.post("/admit")
@admin_required
def admit_annotator():
    """Let the annotator of the form's ``name`` in whatever their qualification (``annotate admit``)."""
    try:
        admit(get_db().engine, request.form.get("name", ""))
    except CocoTasksError as exc:
        return _overview_page(get_db(), str(exc)), 404
    return redirect(url_for("admin.overview"))


@bp.post("/export")
@admin_required
def export():
    """The export (task files, raw votes, completion) as one zip download."""
    campaign = get_db()
    k = campaign.annotators_per_item
    raw = request.form.get("min_votes", str(DEFAULT_MIN_VOTES)).strip()
    min_votes = int(raw) if raw.isascii() and raw.isdigit() else 0
    aggregate = request.form.get("aggregate", "majority")
    if not 1 <= min_votes <= k or aggregate not in AGGREGATIONS:
        error = (f"Min votes must be a whole number between 1 and {k} (the annotators per item), and the "
                 f"aggregation one of {', '.join(AGGREGATIONS)}.")
        return _overview_page(campaign, error), 400
    with tempfile.TemporaryDirectory(prefix="cocotasks-export-") as tmp:
        summary = export_campaign(campaign, tmp, min_votes=min_votes, aggregate=aggregate)
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
            for path in summary["files"]:
                archive.write(path, Path(path).name)
    buffer.seek(0)
    return send_file(buffer, mimetype="application/zip", as_attachment=True, download_name="cocotasks-export.zip")
