"""The framework floor of ``bench_annotate.py``: a trivial Flask app, served by the same gunicorn to the same client.

``POST /api/next`` reads the JSON body and answers a small JSON object, with no session, CSRF or
database; ``GET /login`` answers the readiness probe of the gunicorn helper.
"""

from __future__ import annotations

from flask import Flask, jsonify, request

app = Flask(__name__)


@app.get("/login")
def login() -> str:
    """The page the gunicorn helper polls until the server is up."""
    return "up"


@app.post("/api/next")
def api_next():
    """Parse the request's JSON and answer a fixed one: the least an API call of the annotation app does."""
    body = request.get_json(silent=True)
    return jsonify(job=None, echo=body)
