"""Login (throttled) and logout of server-side sessions."""

from __future__ import annotations

import math

from flask import Blueprint, flash, redirect, render_template, request, session, url_for

from cocotasks.annotate.accounts import authenticate
from cocotasks.annotate.request import SESSION_KEY, get_db, safe_next
from cocotasks.annotate.sessions import end_session, start_session
from cocotasks.annotate.throttle import claim_login_attempt, clear_failed_logins

bp = Blueprint("auth", __name__)


@bp.route("/login", methods=["GET", "POST"])
def login():
    """Show the login form; on valid credentials start a fresh session."""
    if request.method == "POST":
        campaign = get_db()
        name, address = request.form.get("name", ""), request.remote_addr or ""
        wait = claim_login_attempt(campaign.engine, name, address)  # checked and counted as one step
        if wait is not None:
            flash(f"Too many failed logins: try again in {math.ceil(wait / 60)} minutes.")
            return render_template("login.html"), 429, {"Retry-After": str(wait)}
        user = authenticate(campaign.engine, name, request.form.get("password", ""))
        if user is None:
            flash("Wrong name or password.")
            return render_template("login.html"), 401
        clear_failed_logins(campaign.engine, name)
        session.clear()  # no session fixation: a new session for the new identity
        session[SESSION_KEY] = start_session(campaign.engine, user.id, campaign.session_idle_seconds,
                                             campaign.session_lifetime_seconds)
        return redirect(safe_next(request.args.get("next")) or url_for("views.annotate"))
    return render_template("login.html")


@bp.route("/logout", methods=["POST"])
def logout():
    """End the session, on the server as in the browser."""
    end_session(get_db().engine, session[SESSION_KEY])
    session.clear()
    return redirect(url_for("auth.login"))
