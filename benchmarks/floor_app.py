"""The framework floor of the annotation benchmark: a trivial Flask endpoint, served and called like the app."""

from __future__ import annotations

from flask import Flask, jsonify

app = Flask(__name__)


@app.post("/api/next")
def next_job():
    """Nothing to do: what the app's busiest endpoint answers at the end of a campaign, without a database."""
    return jsonify(job=None)
