"""``cocotasks view``: browse a dataset split (and predictions, votes) read-only in the browser."""

from __future__ import annotations

from pathlib import Path

import click

from cocotasks.io.errors import CocoTasksError

LOOPBACK = ("127.0.0.1", "localhost", "::1")


@click.command("view")
@click.option("--annotations", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Folder of task_{t}_{split}.json files.")
@click.option("--images", "images_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Folder of the image files, or the folder above theirs (e.g. coco/ with train2014/); nothing "
                   "outside it is served.")
@click.option("--predictions", type=click.Path(file_okay=False, path_type=Path),
              help="Folder of task_{t}_{split}.json predictions: filter and draw by outcome.")
@click.option("--votes", type=click.Path(dir_okay=False, path_type=Path), help="Raw-votes file of the split.")
@click.option("--split", default="test", show_default=True, type=click.Choice(["train", "test"]))
@click.option("--min-score", type=click.FloatRange(0, 1),
              help="Draw the predictions scored at least this as the model's choice (default: each image's top k, "
                   "k = the objects the majority chose there, at least 1).")
@click.option("--host", default="127.0.0.1", show_default=True, help="Address to listen on.")
@click.option("--port", default=8050, show_default=True, type=click.IntRange(0, 65535))
@click.option("--allow-remote", is_flag=True,
              help="Listen on an address other than loopback: anyone who reaches it sees the dataset (no login).")
def view(annotations: Path, images_dir: Path, predictions: Path | None, votes: Path | None, split: str,
         min_score: float | None, host: str, port: int, allow_remote: bool) -> None:
    """A read-only page: filter by task, COCO class, agreement and prediction outcome; step with the
    keyboard; the address bar links to the image and task shown. No database and no login."""
    if host not in LOOPBACK and not allow_remote:
        raise CocoTasksError(f"--host {host}: the viewer has no login; it listens on loopback only unless "
                             "--allow-remote is given")
    from werkzeug.serving import make_server

    from .app import create_app
    from .viewed_split import ViewedSplit

    viewed = ViewedSplit(annotations, images_dir, split, predictions, votes, min_score)
    server = make_server(host, port, create_app(viewed), threaded=True)
    click.echo(f"viewer: {len(viewed.items)} (task, image) items of {len(viewed.views)} tasks at "
               f"http://{host}:{server.server_port}/ (Ctrl+C to stop)")
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
