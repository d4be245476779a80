"""One section of a run file (``[model]``, ``[training]``, ``[finetune]``) as a frozen dataclass."""

from __future__ import annotations

from dataclasses import asdict, fields
from typing import ClassVar, Self

from cocotasks.io.errors import CocoTasksError


class RunSection:
    """Mixin for settings dataclasses: plain dicts for TOML and checkpoints, unknown keys refused."""

    SECTION: ClassVar[str]

    def to_dict(self) -> dict:
        """Plain dict (tuples as lists) for TOML and checkpoints."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, values: dict) -> Self:
        """Build from a dict; an unknown key is a one-line error naming the section."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise CocoTasksError(f"{cls.SECTION}: unknown setting(s) {unknown}; known: {sorted(known)}")
        return cls(**values)
