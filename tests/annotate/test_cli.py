"""``cocotasks annotate`` end to end: init, import, add-user, users, status, export, serve's refusals."""

from __future__ import annotations

import http.client
import io
import os
import socket
import subprocess
import sys
import time

import pytest
from sqlalchemy import text

from cocotasks.annotate.accounts import authenticate
from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.submissions import submit
from cocotasks.cli import main
from tests.annotate.conftest import lease


def run(argv: list[str], capsys, stdin: str | None = None, monkeypatch=None) -> tuple[int, str, str]:
    if stdin is not None:
        monkeypatch.setattr(sys, "stdin", io.StringIO(stdin))
    try:
        main(argv)
        code = 0
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def test_campaign_from_the_command_line(tmp_path, world, capsys, monkeypatch):
    db = str(tmp_path / "c.db")
    assert run(["annotate", "init", "--db", db], capsys)[0] == 0
    code, out, _ = run(["annotate", "init", "--db", db], capsys)
    assert code == 0 and "5 annotators per item" in out
    code, out, _ = run(
        [
            "annotate",
            "import",
            "--db",
            db,
            "--instances",
            str(world / "instances.json"),
            "--lists",
            str(world / "lists"),
            "--images",
            str(world / "images"),
            "--tasks",
            "10",
        ],
        capsys,
    )
    assert code == 0 and "6 items added" in out
    code, _, err = run(
        ["annotate", "add-user", "--db", db, "ann", "--password-stdin"], capsys, "a long password\n", monkeypatch
    )
    assert code == 0
    code, _, err = run(
        ["annotate", "add-user", "--db", db, "ann", "--password-stdin"], capsys, "a long password\n", monkeypatch
    )
    assert code == 2 and "already exists" in err
    code, _, err = run(
        ["annotate", "add-user", "--db", db, "x", "--role", "boss", "--password-stdin"], capsys, "pw\n", monkeypatch
    )
    assert code == 2
    store = Campaign.open(db)
    user = authenticate(store.engine, "ann", "a long password")
    assert user is not None
    while (item := lease(store, user.id)) is not None:
        submit(store, user.id, item.task, item.image_id, [], True)
    code, out, _ = run(["annotate", "users", "--db", db], capsys)
    assert "ann\tannotator\t6" in out
    code, out, _ = run(["annotate", "status", "--db", db], capsys)
    assert code == 0 and "serve wine" in out and "6/30" in out
    code, out, err = run(["annotate", "export", "--db", db, "--out", str(tmp_path / "out")], capsys)
    assert code == 0 and "6 of 6 items are not complete" in err
    assert (tmp_path / "out" / "task_10_train.json").is_file()
    code, _, err = run(["annotate", "export", "--db", db, "--out", str(tmp_path / "o2"), "--require-complete"], capsys)
    assert code == 2 and err.startswith("error: ") and not (tmp_path / "o2").exists()


def test_bad_import_is_one_line_and_writes_nothing(tmp_path, world, capsys):
    db = str(tmp_path / "c.db")
    run(["annotate", "init", "--db", db], capsys)
    code, _, err = run(
        [
            "annotate",
            "import",
            "--db",
            db,
            "--instances",
            str(world / "instances.json"),
            "--lists",
            str(world / "lists"),
            "--images",
            str(tmp_path),
        ],
        capsys,
    )
    assert code == 2 and "image file not found" in err and err.count("\n") == 1
    with Campaign.open(db).engine.connect() as conn:
        assert conn.execute(text("SELECT COUNT(*) FROM items")).scalar() == 0
    code, _, err = run(["annotate", "status", "--db", str(tmp_path / "other.db")], capsys)
    assert code == 2 and "not initialised" in err


def test_password_never_on_the_command_line(tmp_path, capsys):
    db = str(tmp_path / "c.db")
    run(["annotate", "init", "--db", db], capsys)
    code, _, err = run(["annotate", "add-user", "--db", db, "ann", "--password", "secret123"], capsys)
    assert code == 2 and "No such option" in err


def test_serve_refuses_without_a_secret_key(tmp_path, store, monkeypatch):
    monkeypatch.delenv("COCOTASKS_SECRET_KEY", raising=False)
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "cocotasks.cli",
            "annotate",
            "serve",
            "--db",
            str(tmp_path / "campaign.db"),
            "--instance",
            str(tmp_path / "none"),
            "--port",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2 and "no secret key" in result.stderr


def test_serve_refuses_a_database_it_cannot_write(tmp_path, store, capsys):
    read_only = f"sqlite:///file:{tmp_path / 'campaign.db'}?mode=ro&uri=true"
    code, _, err = run(["annotate", "serve", "--db", read_only, "--dev", "--instance", str(tmp_path / "i")], capsys)
    assert code == 2 and err.splitlines()[-1].startswith("error: the database cannot be written")
    assert "the database cannot be written (attempt to write a readonly database)" in err


def test_set_password_of_an_unknown_user_is_an_error(tmp_path, store, capsys, monkeypatch):
    code, _, err = run(
        ["annotate", "set-password", "--db", str(tmp_path / "campaign.db"), "mallory", "--password-stdin"],
        capsys, "a long password\n", monkeypatch,
    )
    assert code == 2 and "no user named 'mallory'" in err


@pytest.mark.parametrize("option", ["--debug", "--reload"])
def test_serve_has_no_debug_switch(option, tmp_path, capsys):
    code, _, err = run(["annotate", "serve", "--db", str(tmp_path / "c.db"), option], capsys)
    assert code == 2 and "No such option" in err


@pytest.mark.slow
@pytest.mark.parametrize("dev", [False, True], ids=["secret-from-env", "dev-mode"])
def test_serve_runs_gunicorn_on_loopback(dev, tmp_path, store):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {k: v for k, v in os.environ.items() if k not in ("COCOTASKS_SECRET_KEY", "XDG_RUNTIME_DIR")}
    env["HOME"] = str(tmp_path / "home")  # where gunicorn would put its shared control socket
    socket_path = tmp_path / "own.ctl"
    if not dev:
        env["COCOTASKS_SECRET_KEY"] = "serve-test"
    command = [
        sys.executable,
        "-m",
        "cocotasks.cli",
        "annotate",
        "serve",
        "--db",
        str(tmp_path / "campaign.db"),
        "--port",
        str(port),
        "--instance",
        str(tmp_path / "inst"),
        *(["--dev", "--control-socket", str(socket_path)] if dev else []),
    ]
    server = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        status = None
        for _ in range(200):
            try:
                conn = http.client.HTTPConnection("127.0.0.1", port, timeout=2)
                conn.request("GET", "/")
                response = conn.getresponse()
                status, location, server_name = (
                    response.status,
                    response.getheader("Location"),
                    response.getheader("Server"),
                )
                break
            except OSError:
                time.sleep(0.1)
        assert status == 302 and "/login" in location and "gunicorn" in server_name
        assert not (tmp_path / "home" / ".gunicorn").exists()  # never the shared default socket
        for _ in range(100 if dev else 0):  # gunicorn binds its control socket after the first answer
            if socket_path.is_socket():
                break
            time.sleep(0.1)
        assert socket_path.is_socket() == dev  # its own socket when asked for one
    finally:
        server.terminate()
        _, err = server.communicate(timeout=30)
    assert "Booting worker" in err and "debug" not in err.lower()
    assert ("throwaway secret key" in err) == dev
