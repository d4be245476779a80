"""Raw annotator votes: ``{task: {image_id: {annotator: {ann_id: 0|1}}}}`` (the released shape).

One typed definition (:data:`Votes`, decoded and checked by msgspec in one pass): ids are integers
written as JSON does, votes are 0 or 1. A file that does not fit is an error naming its first bad entry,
found by the same types level by level. The columns every consumer reads are
:class:`cocotasks.vote_table.VoteTable`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import msgspec
import orjson

from cocotasks.io.atomic import write_json_atomic
from cocotasks.io.errors import CocoTasksError, input_error
from cocotasks.io.jsonio import gc_paused, parse_json, read_json_bytes

Vote = Literal[0, 1]
Ballot = dict[int, Vote]  # one annotator's votes on one image: {ann_id: 0|1}
ImageVotes = dict[str, Ballot]
TaskVotes = dict[int, ImageVotes]
Votes = dict[int, TaskVotes]
# from the file down to one vote: what each level holds, in words and as a type
_LEVELS = (("{task: {image_id: {annotator: {ann_id: 0|1}}}}", Votes), ("{image_id: {annotator: votes}}", TaskVotes),
           ("{annotator: votes}", ImageVotes), ("{ann_id: 0|1}", Ballot), ("0 or 1", Vote))
_DECODERS = [msgspec.json.Decoder(kind) for _, kind in _LEVELS]
_INT_KEY = msgspec.json.Decoder(dict[int, object])


def read_votes(path: str | Path) -> Votes:
    """Read and check a raw-votes file: int task, image and object ids, str annotators, 0/1 votes."""
    data = read_json_bytes(path)
    try:
        with gc_paused():
            return _DECODERS[0].decode(data)
    except msgspec.ValidationError:
        raise _first_bad_entry(parse_json(data, path), path) from None
    except msgspec.DecodeError:
        parse_json(data, path)  # names the JSON problem
        raise  # pragma: no cover - orjson and msgspec agree on what is JSON


def _first_bad_entry(doc: object, path: str | Path) -> CocoTasksError:
    """The error for the first entry of ``doc`` (the parsed file) that does not fit :data:`Votes`."""
    where: list[str] = []
    for depth, (shape, _) in enumerate(_LEVELS):
        field = ".".join(where) or None
        if depth == len(_LEVELS) - 1:
            return input_error(path, field, f"vote must be 0 or 1, got {doc!r}")
        if not isinstance(doc, dict):
            return input_error(path, field, f"expected {shape}")
        for key, child in doc.items():
            if depth != 2 and not _fits(_INT_KEY, {key: 0}):
                return input_error(path, ".".join([*where, key]), f"expected an integer id, got {key!r}")
            if not _fits(_DECODERS[depth + 1], child):
                where.append(str(key))
                doc = child
                break
    raise AssertionError("votes refused by msgspec but no bad entry found")  # pragma: no cover


def _fits(decoder: msgspec.json.Decoder, value: object) -> bool:
    try:
        decoder.decode(orjson.dumps(value))
    except msgspec.ValidationError:
        return False
    return True


def write_votes(path: str | Path, votes: Votes) -> None:
    """Write raw votes atomically in the released shape (string keys)."""
    doc = {
        str(t): {str(i): {a: {str(k): v for k, v in vs.items()} for a, vs in ann.items()} for i, ann in imgs.items()}
        for t, imgs in votes.items()
    }
    write_json_atomic(path, doc)
