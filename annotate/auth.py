"""Login (throttled) and logout of server-side sessions."""

from __future__ import annotations

import math

from flask import Blueprint, flash, redirect, render_template, request, session, url_for

from cocotasks.annotate.context import SESSION_KEY, get_db, safe_next

bp = Blueprint("auth", __name__)


@bp.route("/login", methods=["GET", "POST"])
def login():
    """Show the login form; on valid credentials start a fresh session."""
    if request.method == "POST":
        store = get_db()
        name, address = request.form.get("name", ""), request.remote_addr or ""
        wait = store.claim_login_attempt(name, address)  # checked and counted as one step
        if wait is not None:
            flash(f"Too many failed logins: try again in {math.ceil(wait / 60)} minutes.")
            return render_template("login.html"), 429, {"Retry-After": str(wait)}
        user = store.authenticate(name, request.form.get("password", ""))
        if user is None:
            flash("Wrong name or password.")
            return render_template("login.html"), 401
        store.clear_failed_logins(name)
        session.clear()  # no session fixation: a new session for the new identity
        session[SESSION_KEY] = store.start_session(user.id)
        return redirect(safe_next(request.args.get("next")) or url_for("views.annotate"))
    return render_template("login.html")


@bp.route("/logout", methods=["POST"])
def logout():
    """End the session, on the server as in the browser."""
    get_db().end_session(session[SESSION_KEY])
    session.clear()
    return redirect(url_for("auth.login"))
