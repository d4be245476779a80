"""The read-only viewer: one page and a JSON API over a :class:`ViewedSplit`, as the ``viewer`` blueprint.

Only GET routes exist. Images are served by id, only those of the split and only from inside
the images folder. The overlay's script, styles and stage partial, and the security headers, come
from the shared web layer (:mod:`cocotasks.web`), which the annotation app registers too.
"""

from __future__ import annotations

from flask import Blueprint, Flask, abort, current_app, jsonify, render_template, request, send_file

from cocotasks import web

from .viewed_split import AGREEMENTS, OUTCOMES, ViewedSplit

SPLIT_KEY = "VIEWER_SPLIT"
bp = Blueprint("viewer", __name__, static_folder="static", static_url_path="/static", template_folder="templates")


def _split() -> ViewedSplit:
    return current_app.config[SPLIT_KEY]


def _optional_int(name: str) -> int | None:
    value = request.args.get(name, "")
    if value == "":
        return None
    if not value.isdigit():
        abort(400, description=f"{name} must be a number")
    return int(value)


def _choice(name: str, allowed: object) -> str | None:
    value = request.args.get(name, "") or None
    if value is not None and value not in allowed:
        abort(400, description=f"{name} must be one of {', '.join(allowed)}")
    return value


@bp.get("/")
def page():
    return render_template("view.html")


@bp.get("/api/facets")
def facets():
    return jsonify(_split().facets())


@bp.get("/api/items")
def items():
    chosen = _split().select(_optional_int("task"), _optional_int("category"), _choice("agreement", AGREEMENTS),
                               _choice("outcome", OUTCOMES))
    return jsonify([{"task": i.task, "image": i.image_id} for i in chosen])


@bp.get("/api/item/<int:task>/<int:image_id>")
def item(task: int, image_id: int):
    found = _split().item_json(task, image_id)
    if found is None:
        abort(404)
    return jsonify(found)


@bp.get("/image/<int:image_id>")
def image(image_id: int):
    path = _split().image_file(image_id)
    if path is None:
        abort(404)
    return send_file(path, max_age=3600)


def _error(exc):
    return jsonify({"error": exc.description}), exc.code


def create_app(viewed: ViewedSplit) -> Flask:
    """A Flask app serving ``viewed`` read-only (no database, no login, no secrets)."""
    app = Flask(__name__, static_folder=None)
    app.config[SPLIT_KEY] = viewed
    web.install(app)
    app.register_blueprint(bp)
    for code in (400, 404, 405):
        app.register_error_handler(code, _error)
    return app
