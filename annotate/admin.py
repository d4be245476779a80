"""The admin pages: progress per task and annotator, live agreement, and the dataset export as a zip."""

from __future__ import annotations

import io
import tempfile
import zipfile
from pathlib import Path

from flask import Blueprint, render_template, request, send_file

from cocotasks.annotate.auth import admin_required
from cocotasks.annotate.context import get_db
from cocotasks.annotate.export import DEFAULT_MIN_VOTES, campaign_report, export_campaign

bp = Blueprint("admin", __name__, url_prefix="/admin")


@bp.get("/")
@admin_required
def overview():
    """Progress per task and annotator, and the pairwise agreement per task."""
    return render_template("admin.html", report=campaign_report(get_db()), min_votes=DEFAULT_MIN_VOTES)


@bp.post("/export")
@admin_required
def export():
    """The export (task files, raw votes, completion) as one zip download."""
    store = get_db()
    k = store.annotators_per_item
    raw = request.form.get("min_votes", str(DEFAULT_MIN_VOTES)).strip()
    min_votes = int(raw) if raw.isascii() and raw.isdigit() else 0
    if not 1 <= min_votes <= k:
        error = f"Min votes must be a whole number between 1 and {k} (the annotators per item)."
        return render_template(
            "admin.html", report=campaign_report(store), min_votes=DEFAULT_MIN_VOTES, error=error
        ), 400
    with tempfile.TemporaryDirectory(prefix="cocotasks-export-") as tmp:
        summary = export_campaign(store, tmp, min_votes=min_votes)
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
            for path in summary["files"]:
                archive.write(path, Path(path).name)
    buffer.seek(0)
    return send_file(buffer, mimetype="application/zip", as_attachment=True, download_name="cocotasks-export.zip")
