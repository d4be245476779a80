"""``cocotasks annotate``: create, fill, serve, watch and export an annotation campaign."""

from __future__ import annotations

import functools
import secrets
import sys
from pathlib import Path

import click

from cocotasks.aggregation import AGGREGATIONS
from cocotasks.annotate import accounts
from cocotasks.annotate.accounts import ROLES
from cocotasks.annotate.campaign import DEFAULT_LEASE_SECONDS, Campaign
from cocotasks.annotate.db import DEFAULT_PASS_SCORE, DEFAULT_WAIT_SECONDS, read_tx
from cocotasks.annotate.gold_import import DEFAULT_GOLD_RATE
from cocotasks.annotate.qualification import set_qualification
from cocotasks.annotate.schema import DEFAULT_ANNOTATORS_PER_ITEM
from cocotasks.annotate.submissions import gold_items, set_redundancy, stop_rule
from cocotasks.cli_options import parse_task_numbers
from cocotasks.io.errors import CocoTasksError
from cocotasks.quality import FLAG_RULE

db_option = click.option(
    "--db",
    "db_url",
    required=True,
    envvar="COCOTASKS_DB",
    help="Database: an SQLite file path or URL, or postgresql://user@host/name (env COCOTASKS_DB).",
)


@click.group()
def annotate() -> None:
    """Run an annotation campaign: init, import, import-gold, add-user, set-password, suspend, admit, serve, status,
    quality, export."""


@annotate.command()
@db_option
@click.option(
    "--annotators-per-item",
    default=DEFAULT_ANNOTATORS_PER_ITEM,
    show_default=True,
    help="K: annotators per (task, image); set when the campaign is created.",
)
@click.option(
    "--max-annotators-per-item",
    "max_annotators",
    type=int,
    default=None,
    help="M: adaptive redundancy gives an unsettled item more annotators, up to M in all [default: K, off].",
)
@click.option(
    "--agreement-target",
    type=float,
    default=None,
    help="A: after its votes, an item whose least-agreed object has a majority share below A gets one more "
    "annotator (up to M); e.g. 0.65 reopens every 3-2 split [default: 0, off].",
)
@click.option(
    "--stop-confidence",
    type=float,
    default=None,
    help="C: stop when confident: after K votes an item is settled when every object's posterior of its most "
    "likely label, under the campaign's Dawid–Skene annotator model, is at least C, else it gets one more "
    "annotator (up to M); e.g. 0.99 [default: 0, off].",
)
@click.option("--qualification", "qualification_jobs", type=int, default=None,
              help="N: a new annotator's first N jobs are gold items; then whoever scores below "
              "--qualification-pass gets no live job and their votes never count [default: 0, off].")
@click.option("--qualification-pass", "qualification_pass", type=float, default=None,
              help=f"P: the least share of gold objects answered right to pass [default: {DEFAULT_PASS_SCORE}].")
def init(db_url: str, annotators_per_item: int, max_annotators: int | None, agreement_target: float | None,
         stop_confidence: float | None, qualification_jobs: int | None, qualification_pass: float | None) -> None:
    """Create the campaign database, or upgrade an existing one to this version's schema.

    M, A, C, N and P may be changed later by running init again with them (A or C, not both).
    """
    campaign = Campaign.create(db_url, annotators_per_item)
    k = campaign.annotators_per_item
    most, target = set_redundancy(campaign.engine, k, max_annotators, agreement_target, stop_confidence)
    qualification = set_qualification(campaign.engine, qualification_jobs, qualification_pass)
    with read_tx(campaign.engine) as conn:
        rule = stop_rule(conn, k)
        gold = gold_items(conn)
    how = (f"stop when confident: {k} to {most} annotators, settled at {rule.confidence:g}" if rule
           else f"up to {most} below agreement {target:g}" if target > 0 else "off")
    qualified = (f"{qualification.jobs} gold jobs, pass {qualification.pass_score:g}" if qualification else "off")
    click.echo(f"campaign database ready ({k} annotators per item; adaptive redundancy {how}; "
               f"qualification {qualified})")
    if qualification:
        if gold == 0:
            click.echo("warning: no gold items yet (import-gold): until then no annotator gets a job", err=True)
        elif gold < qualification.jobs:
            click.echo(f"warning: only {gold} gold items: annotators qualify on all {gold}", err=True)


@annotate.command("import")
@db_option
@click.option(
    "--instances",
    "instances",
    multiple=True,
    required=True,
    type=click.Path(path_type=Path),
    help="COCO instances file (repeat for train and val).",
)
@click.option(
    "--lists",
    "lists_dir",
    required=True,
    type=click.Path(path_type=Path),
    help="Folder of image lists imgIds_task_{t}_{train|test}.txt (the sampling output).",
)
@click.option(
    "--images",
    "images_dir",
    required=True,
    type=click.Path(path_type=Path),
    help="Folder holding the image files (file_name of the instances).",
)
@click.option("--tasks", default=None, help="Only these tasks, e.g. 1,3,10 (default: every list found).")
@click.option("--catalogue", type=click.Path(path_type=Path), default=None, help="Task catalogue (default: built-in).")
def import_(
    db_url: str,
    instances: tuple[Path, ...],
    lists_dir: Path,
    images_dir: Path,
    tasks: str | None,
    catalogue: Path | None,
) -> None:
    """Import images, objects with masks, and (task, image) items; all or nothing."""
    from cocotasks.annotate.importer import import_campaign
    from cocotasks.catalogue import load_catalogue

    added = import_campaign(Campaign.open(db_url).engine, instances, lists_dir, images_dir,
                            tasks=parse_task_numbers(tasks), catalogue=load_catalogue(catalogue))
    click.echo(", ".join(f"{n} {what}" for what, n in added.items()) + " added")


@annotate.command("add-user")
@db_option
@click.argument("name")
@click.option("--role", type=click.Choice(ROLES), default="annotator", show_default=True)
@click.option("--password-stdin", is_flag=True, help="Read the password from the first line of standard input.")
def add_user(db_url: str, name: str, role: str, password_stdin: bool) -> None:
    """Add a user; the password comes from a prompt or stdin, never from the command line."""
    user = accounts.add_user(Campaign.open(db_url).engine, name, role, _read_password(password_stdin))
    click.echo(f"added {user.role} {user.name}")


@annotate.command("set-password")
@db_option
@click.argument("name")
@click.option("--password-stdin", is_flag=True, help="Read the password from the first line of standard input.")
def set_password(db_url: str, name: str, password_stdin: bool) -> None:
    """Give a user a new password; every session of theirs ends at once."""
    user = accounts.set_password(Campaign.open(db_url).engine, name, _read_password(password_stdin))
    click.echo(f"new password for {user.name}; their sessions have ended")


def _read_password(from_stdin: bool) -> str:
    """A password from a hidden prompt (asked twice) or the first line of stdin, never from the command line."""
    if from_stdin:
        return sys.stdin.readline().rstrip("\r\n")
    return click.prompt("Password", hide_input=True, confirmation_prompt=True)


def _suspension_command(suspended: bool, summary: str) -> click.Command:
    @annotate.command("suspend" if suspended else "unsuspend", help=summary)
    @db_option
    @click.argument("name")
    def command(db_url: str, name: str) -> None:
        from cocotasks.annotate.suspension import set_suspended

        items = set_suspended(Campaign.open(db_url).engine, name, suspended)
        verb, how = ("suspended", "without") if suspended else ("restored", "with")
        click.echo(f"{verb} {name}: {items} items recounted {how} their votes")

    return command


suspend = _suspension_command(
    True, "Suspend an annotator: no login, their votes leave aggregation and the K count, their items reopen."
)
unsuspend = _suspension_command(
    False, "Restore a suspended annotator: login and votes count again (an item may then hold more than K votes)."
)


@annotate.command()
@db_option
@click.argument("name")
def admit(db_url: str, name: str) -> None:
    """Let an annotator in whatever their qualification: they get live jobs and their votes count."""
    from cocotasks.annotate.qualification import admit as let_in

    items = let_in(Campaign.open(db_url).engine, name)
    click.echo(f"let {name} in: {items} items recounted with their votes")


@annotate.command("import-gold")
@db_option
@click.option("--annotations", "annotations_dir", required=True, type=click.Path(path_type=Path),
              help="Folder of released-format task files task_{t}_{split}.json: the known answers.")
@click.option("--images", "images_dir", default=None, type=click.Path(path_type=Path),
              help="Folder of the image files, for gold images not yet in the campaign.")
@click.option("--rate", default=DEFAULT_GOLD_RATE, show_default=True, type=float,
              help="Share of each annotator's jobs that are gold items.")
def import_gold(db_url: str, annotations_dir: Path, images_dir: Path | None, rate: float) -> None:
    """Import gold items: served like any job at --rate, scored in `quality`, never exported."""
    from cocotasks.annotate.gold_import import import_gold as run_import

    added = run_import(Campaign.open(db_url).engine, annotations_dir, images_dir, rate)
    click.echo(", ".join(f"{n} {what}" for what, n in added.items()) + f" imported; gold rate {rate:g}")


@annotate.command(epilog=FLAG_RULE)
@db_option
@click.option("--out", "out_file", default=None, type=click.Path(path_type=Path), help="Also write the table as CSV.")
def quality(db_url: str, out_file: Path | None) -> None:
    """Per-annotator quality: agreement with the others, Dawid–Skene sensitivity and specificity, gold accuracy.

    Columns: annotator, jobs, agreement (with the majority of the other annotators of the same objects,
    ties left out), ds_sensitivity and ds_specificity (one Dawid–Skene model over the whole campaign),
    gold_accuracy (share of gold objects answered right; empty without gold), seconds_per_job (median
    time between consecutive submissions), flagged; with qualification also qualification (in progress k/N,
    qualified, not qualified, let in by admin) and qualification_score.
    """
    from cocotasks.annotate.campaign_quality import campaign_quality
    from cocotasks.io.atomic import write_text_atomic
    from cocotasks.quality import quality_csv

    text = quality_csv(campaign_quality(Campaign.open(db_url).engine))
    click.echo(text, nl=False)
    if out_file is not None:
        write_text_atomic(out_file, text)


@annotate.command()
@db_option
def users(db_url: str) -> None:
    """List users with their role and number of finished jobs."""
    for user in accounts.users(Campaign.open(db_url).engine):
        click.echo(f"{user['name']}\t{user['role']}\t{user['submitted']}")


@annotate.command()
@db_option
@click.option("--host", default="127.0.0.1", show_default=True)
@click.option("--port", default=5000, show_default=True, type=int)
@click.option(
    "--workers",
    default=None,
    type=int,
    help="gunicorn worker processes [default: one per CPU core, at most 2 for SQLite, whose writes are "
    "serialised (measured, see the README)].",
)
@click.option("--threads", default=None, type=int, help="Threads per worker [default: 4, measured, see the README].")
@click.option(
    "--instance",
    type=click.Path(path_type=Path),
    default=None,
    help="Instance folder with config.py (SECRET_KEY, ...); default ./instance or $COCOTASKS_INSTANCE.",
)
@click.option(
    "--lease-seconds",
    default=DEFAULT_LEASE_SECONDS,
    show_default=True,
    type=float,
    help="How long a job stays reserved for the annotator who got it.",
)
@click.option(
    "--db-wait-seconds",
    default=DEFAULT_WAIT_SECONDS,
    show_default=True,
    type=click.FloatRange(min=0.001),
    help="The longest one request waits for a database lock or connection; then 503 with Retry-After.",
)
@click.option(
    "--secure-cookies",
    is_flag=True,
    envvar="COCOTASKS_SECURE_COOKIES",
    help="Send the session cookie over HTTPS only (served over TLS, e.g. behind a reverse proxy) "
    "(env COCOTASKS_SECURE_COOKIES=1).",
)
@click.option(
    "--proxies",
    default=None,
    type=click.IntRange(min=0),
    envvar="COCOTASKS_PROXIES",
    help="Reverse proxies in front whose X-Forwarded-For/-Proto/-Host to trust [default: 0] (env COCOTASKS_PROXIES).",
)
@click.option(
    "--control-socket",
    type=click.Path(path_type=Path),
    default=None,
    help="gunicorn's control socket for this server (default: none, so servers never share one).",
)
@click.option("--dev", is_flag=True, help="Development: allow a throwaway secret key when none is configured.")
def serve(
    db_url: str,
    host: str,
    port: int,
    workers: int | None,
    threads: int | None,
    instance: Path | None,
    lease_seconds: float,
    db_wait_seconds: float,
    secure_cookies: bool,
    proxies: int | None,
    control_socket: Path | None,
    dev: bool,
) -> None:
    """Serve the annotation app (gunicorn; never in debug mode) on a database it can write."""
    from cocotasks.annotate.app import create_app
    from cocotasks.annotate.request import CAMPAIGN_KEY
    from cocotasks.annotate.schema import check_writable
    from cocotasks.annotate.serve import serve as run_server
    from cocotasks.annotate.serve import serve_shape

    if (workers is not None and workers < 1) or (threads is not None and threads < 1):
        raise CocoTasksError("--workers and --threads must be at least 1")
    workers, threads = serve_shape(db_url, workers, threads)

    config: dict = {"DATABASE_URL": db_url, "LEASE_SECONDS": lease_seconds, "DB_WAIT_SECONDS": db_wait_seconds}
    if proxies is not None:
        config["TRUSTED_PROXIES"] = proxies
    if secure_cookies:
        config["SESSION_COOKIE_SECURE"] = True
    if instance is not None:
        config["INSTANCE_PATH"] = str(instance)
    try:  # fail here, before forking, on bad configuration or a database that cannot be written
        campaign = create_app(config).extensions[CAMPAIGN_KEY]
    except CocoTasksError as exc:
        if not dev or "secret key" not in str(exc):
            raise
        config["SECRET_KEY"] = secrets.token_hex(32)
        click.echo("dev mode: using a throwaway secret key; sessions end when the server stops", err=True)
        campaign = create_app(config).extensions[CAMPAIGN_KEY]
    try:
        check_writable(campaign.engine)
    finally:
        campaign.close()
    run_server(functools.partial(create_app, config), host, port, workers, threads, control_socket)


@annotate.command()
@db_option
def status(db_url: str) -> None:
    """Progress per task and annotator, and the agreement so far."""
    from cocotasks.annotate.export import campaign_report

    report = campaign_report(Campaign.open(db_url))
    budget = report["budget"]
    click.echo(f"{report['annotators_per_item']} annotators per item, {report['leases']} jobs leased now")
    click.echo(f"votes spent {budget['spent']} of a budget of {budget['budget']} ({budget['items']} items × "
               f"{budget['max_annotators_per_item']}; {budget['base']} at K): {budget['gold']} on gold, "
               f"{budget['suspended']} by suspended annotators")
    if report["states"]:
        states = report["states"]
        model = (f"model fitted on {states['model_votes']} votes" if states["model_votes"]
                 else "the prior model, no fit yet")
        click.echo(f"stop when confident at {states['confidence']:g} ({model}): {states['settled']} items "
                   f"settled, {states['open']} open, {states['at the cap']} at the cap")
    click.echo("task  name                          items  complete   votes/wanted  agreement")
    for t in report["tasks"]:
        agreement = "-" if t["agreement"] is None else f"{t['agreement']:.3f}"
        click.echo(
            f"{t['task']:>4}  {t['name'][:28]:<28} {t['items']:>6} {t['complete']:>9} "
            f"{t['votes']:>7}/{t['wanted']:<6} {agreement:>9}"
        )
    click.echo("annotator            role       finished")
    for user in report["annotators"]:
        click.echo(f"{user['name'][:20]:<20} {user['role']:<10} {user['submitted']:>8}")


@annotate.command()
@db_option
@click.option("--out", "out_dir", required=True, type=click.Path(path_type=Path),
              help="Folder for the task files, e.g. dataset/annotations.")
@click.option("--votes-out", "votes_dir", type=click.Path(path_type=Path),
              help="Folder for votes, soft labels and completion.csv, e.g. dataset/ [default: the --out folder].")
@click.option("--min-votes", default=3, show_default=True, type=int, help="Votes needed for 'preferred'.")
@click.option("--require-complete", is_flag=True, help="Fail unless every item has all its annotators.")
@click.option("--aggregate", type=click.Choice(AGGREGATIONS), default="majority", show_default=True,
              help="majority: >= --min-votes (the paper); dawid-skene: one model over the whole campaign.")
def export(db_url: str, out_dir: Path, votes_dir: Path | None, min_votes: int, require_complete: bool,
           aggregate: str) -> None:
    """Write task_{t}_{split}.json (to --out), soft_labels_{split}.json, votes_{split}.json and completion.csv
    (to --votes-out).

    Soft labels are {task: {image_id: {ann_id: p_preferred}}}: the vote share, or the Dawid–Skene
    posterior with --aggregate dawid-skene. Gold items and suspended annotators' votes are left out.
    """
    from cocotasks.annotate.export import export_campaign

    summary = export_campaign(Campaign.open(db_url), out_dir, min_votes=min_votes, require_complete=require_complete,
                              aggregate=aggregate, votes_dir=votes_dir)
    where = out_dir if votes_dir in (None, out_dir) else f"{out_dir} and {votes_dir}"
    click.echo(f"wrote {len(summary['files'])} files to {where}")
    if summary["incomplete"]:
        click.echo(f"warning: {summary['incomplete']} of {summary['items']} items are not complete yet", err=True)
