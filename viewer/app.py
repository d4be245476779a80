"""The read-only viewer app: one page, a JSON API over a :class:`Catalog`, images, the overlay's files.

Only GET routes exist. Images are served by id, only those of the catalogue and only from inside
the images folder; the annotation app's ``overlay.js`` and ``style.css`` are served by name from
an allow-list, nothing else of its static folder; its ``_overlay_stage.html`` partial draws the stage.
"""

from __future__ import annotations

from importlib import resources

from flask import Flask, abort, jsonify, render_template, request, send_file, send_from_directory
from jinja2 import ChoiceLoader, FileSystemLoader

from .catalog import AGREEMENTS, OUTCOMES, Catalog

SHARED_STATIC = ("overlay.js", "style.css", "favicon.svg")  # from cocotasks.annotate's static folder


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


def create_app(catalog: Catalog) -> Flask:
    """A Flask app serving ``catalog`` read-only (no database, no login, no secrets)."""
    app = Flask(__name__)
    app.config["VIEWER_CATALOG"] = catalog
    annotate = resources.files("cocotasks.annotate")
    shared = annotate.joinpath("static")
    # the image stage partial (_overlay_stage.html) comes from the annotation app's templates
    app.jinja_loader = ChoiceLoader([app.jinja_loader, FileSystemLoader(str(annotate.joinpath("templates")))])

    @app.get("/")
    def page():
        return render_template("view.html")

    @app.get("/api/facets")
    def facets():
        return jsonify(catalog.facets())

    @app.get("/api/items")
    def items():
        chosen = catalog.select(_optional_int("task"), _optional_int("category"), _choice("agreement", AGREEMENTS),
                                _choice("outcome", OUTCOMES))
        return jsonify([{"task": i.task, "image": i.image_id} for i in chosen])

    @app.get("/api/item/<int:task>/<int:image_id>")
    def item(task: int, image_id: int):
        found = catalog.item_json(task, image_id)
        if found is None:
            abort(404)
        return jsonify(found)

    @app.get("/image/<int:image_id>")
    def image(image_id: int):
        path = catalog.image_file(image_id)
        if path is None:
            abort(404)
        return send_file(path, max_age=3600)

    @app.get("/shared/<name>")
    def shared_static(name: str):
        if name not in SHARED_STATIC:
            abort(404)
        return send_from_directory(str(shared), name, max_age=0)

    @app.errorhandler(400)
    @app.errorhandler(404)
    @app.errorhandler(405)
    def error(exc):
        return jsonify({"error": exc.description}), exc.code

    @app.after_request
    def headers(response):
        response.headers["Content-Security-Policy"] = ("default-src 'self'; img-src 'self'; style-src 'self'; "
                                                       "script-src 'self'")
        response.headers["X-Content-Type-Options"] = "nosniff"
        response.headers["Referrer-Policy"] = "no-referrer"
        return response

    return app
