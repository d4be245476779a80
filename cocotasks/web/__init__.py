"""The web layer both apps register: the overlay's script, styles and stage partial, and the security headers.

``install(app)`` adds the ``web`` blueprint (its files at ``/shared/<name>``, its ``_overlay_stage.html``
partial for templates) and the headers every answer gets.
"""

from __future__ import annotations

from flask import Blueprint, Flask, Response

SECURITY_HEADERS = (
    ("X-Content-Type-Options", "nosniff"),
    ("X-Frame-Options", "DENY"),
    ("Referrer-Policy", "same-origin"),
    ("Content-Security-Policy", "default-src 'self'; img-src 'self' data:; style-src 'self'; script-src 'self'"),
)

bp = Blueprint("web", __name__, static_folder="static", static_url_path="/shared", template_folder="templates")


def install(app: Flask) -> None:
    """Register the shared files and the security headers on ``app``."""
    app.register_blueprint(bp)
    app.after_request(security_headers)


def security_headers(response: Response) -> Response:
    """Every answer gets :data:`SECURITY_HEADERS`, unless its view set one itself (one pass over its headers)."""
    present = {name.lower() for name, _ in response.headers}
    response.headers.extend([(name, value) for name, value in SECURITY_HEADERS if name.lower() not in present])
    return response
