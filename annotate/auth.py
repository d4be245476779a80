"""Login and logout, and the decorator that keeps annotators out of admin routes."""

from __future__ import annotations

import functools
from collections.abc import Callable

from flask import Blueprint, abort, flash, redirect, render_template, request, session, url_for

from cocotasks.annotate.context import current_user, get_db
from cocotasks.annotate.guards import safe_next

bp = Blueprint("auth", __name__)


@bp.route("/login", methods=["GET", "POST"])
def login():
    """Show the login form; on valid credentials start a fresh session."""
    if request.method == "POST":
        user = get_db().authenticate(request.form.get("name", ""), request.form.get("password", ""))
        if user is None:
            flash("Wrong name or password.")
            return render_template("login.html"), 401
        session.clear()  # no session fixation: a new session for the new identity
        session["user_id"] = user.id
        return redirect(safe_next(request.args.get("next")) or url_for("views.annotate"))
    return render_template("login.html")


@bp.route("/logout", methods=["POST"])
def logout():
    """End the session."""
    session.clear()
    return redirect(url_for("auth.login"))


def admin_required(view: Callable) -> Callable:
    """Answer 403 unless the logged-in user is an admin."""

    @functools.wraps(view)
    def wrapped(*args, **kwargs):
        user = current_user()
        if user is None or not user.is_admin:
            abort(403)
        return view(*args, **kwargs)

    return wrapped
