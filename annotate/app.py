"""The Flask application factory of the annotation tool: configuration, blueprints, login and CSRF guards."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from flask import Flask
from werkzeug.middleware.proxy_fix import ProxyFix
from werkzeug.routing import IntegerConverter

from cocotasks import web
from cocotasks.annotate import admin, auth, request, views
from cocotasks.annotate.campaign import DEFAULT_IDLE_SECONDS, DEFAULT_LEASE_SECONDS, DEFAULT_LIFETIME_SECONDS, Campaign
from cocotasks.annotate.db import DEFAULT_WAIT_SECONDS, MAX_ID
from cocotasks.annotate.refit import REFIT_CHECK_SECONDS, REFIT_EVERY_VOTES, Refitter
from cocotasks.io.errors import CocoTasksError

SECRET_ENV = "COCOTASKS_SECRET_KEY"
DB_ENV = "COCOTASKS_DB"
INSTANCE_ENV = "COCOTASKS_INSTANCE"
SECURE_COOKIES_ENV = "COCOTASKS_SECURE_COOKIES"
PROXIES_ENV = "COCOTASKS_PROXIES"


class IdConverter(IntegerConverter):
    """``<int:...>`` in a URL: a non-negative integer a database can hold (larger ones match no route: 404)."""

    def __init__(self, map, *args, **kwargs) -> None:
        kwargs.setdefault("max", MAX_ID)
        super().__init__(map, *args, **kwargs)


def create_app(config: Mapping[str, Any] | None = None) -> Flask:
    """Build the app. Configuration, later entries winning: defaults, ``<instance>/config.py``,
    the environment (``COCOTASKS_DB``, ``COCOTASKS_SECRET_KEY``, ``COCOTASKS_SECURE_COOKIES=1``,
    ``COCOTASKS_PROXIES=N``), then ``config``.

    The instance folder is ``config["INSTANCE_PATH"]``, ``$COCOTASKS_INSTANCE`` or ``./instance``.
    Without a ``SECRET_KEY`` or a ``DATABASE_URL`` the app refuses to start. ``SESSION_COOKIE_SECURE``
    sends the cookie over HTTPS only; ``TRUSTED_PROXIES`` (N) trusts the ``X-Forwarded-*`` headers of
    N reverse proxies in front (werkzeug's ProxyFix); ``SESSION_IDLE_SECONDS`` and
    ``SESSION_LIFETIME_SECONDS`` end sessions; ``REFIT_CHECK_SECONDS`` is how often a server process asks
    whether the stop rule's annotator model is due a refit (0: never), ``REFIT_EVERY_VOTES`` how many counted
    votes apart refits are at least (see :mod:`.refit`).
    """
    config = dict(config or {})
    instance = Path(config.pop("INSTANCE_PATH", None) or os.environ.get(INSTANCE_ENV) or "instance").resolve()
    app = Flask(__name__, instance_path=str(instance), instance_relative_config=True)
    app.config.from_mapping(
        DATABASE_URL=None,
        LEASE_SECONDS=DEFAULT_LEASE_SECONDS,
        DB_WAIT_SECONDS=DEFAULT_WAIT_SECONDS,
        SESSION_COOKIE_HTTPONLY=True,
        SESSION_COOKIE_SAMESITE="Lax",
        SESSION_COOKIE_SECURE=False,
        SESSION_IDLE_SECONDS=DEFAULT_IDLE_SECONDS,
        SESSION_LIFETIME_SECONDS=DEFAULT_LIFETIME_SECONDS,
        TRUSTED_PROXIES=0,
        WTF_CSRF_TIME_LIMIT=None,  # the token lives as long as the login session
        MAX_CONTENT_LENGTH=1 << 20,
        REFIT_CHECK_SECONDS=REFIT_CHECK_SECONDS,
        REFIT_EVERY_VOTES=REFIT_EVERY_VOTES,
    )
    app.config.from_pyfile("config.py", silent=True)
    if os.environ.get(DB_ENV):
        app.config["DATABASE_URL"] = os.environ[DB_ENV]
    if os.environ.get(SECRET_ENV):
        app.config["SECRET_KEY"] = os.environ[SECRET_ENV]
    if os.environ.get(SECURE_COOKIES_ENV):
        app.config["SESSION_COOKIE_SECURE"] = os.environ[SECURE_COOKIES_ENV].lower() in ("1", "true", "yes", "on")
    if os.environ.get(PROXIES_ENV):
        app.config["TRUSTED_PROXIES"] = _count(os.environ[PROXIES_ENV], f"${PROXIES_ENV}")
    app.config.update(config)
    if not app.config.get("SECRET_KEY"):
        raise CocoTasksError(f"no secret key: set ${SECRET_ENV} or SECRET_KEY in {instance / 'config.py'}")
    if not app.config.get("DATABASE_URL"):
        raise CocoTasksError(f"no database: pass --db URL, set ${DB_ENV} or DATABASE_URL in {instance / 'config.py'}")
    campaign = Campaign.open(
        app.config["DATABASE_URL"],
        app.config["LEASE_SECONDS"],
        wait_seconds=float(app.config["DB_WAIT_SECONDS"]),
        session_idle_seconds=app.config["SESSION_IDLE_SECONDS"],
        session_lifetime_seconds=app.config["SESSION_LIFETIME_SECONDS"],
    )
    proxies = _count(app.config["TRUSTED_PROXIES"], "TRUSTED_PROXIES")
    if proxies:
        app.wsgi_app = ProxyFix(app.wsgi_app, x_for=proxies, x_proto=proxies, x_host=proxies, x_port=proxies)
    request.install(app, campaign)
    # the stop rule's annotator model, refitted in a thread of its own (off the request path)
    Refitter(campaign.engine, float(app.config["REFIT_CHECK_SECONDS"]), int(app.config["REFIT_EVERY_VOTES"])).start()
    app.url_map.converters["int"] = IdConverter
    app.register_blueprint(auth.bp)
    app.register_blueprint(views.bp)
    app.register_blueprint(admin.bp)
    web.install(app)
    return app


def _count(value: object, name: str) -> int:
    try:
        count = int(value)
    except (TypeError, ValueError):
        count = -1
    if count < 0:
        raise CocoTasksError(f"{name} must be a whole number of proxies (0 or more), got {value!r}")
    return count
