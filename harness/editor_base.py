"""What every editor is, below the editors themselves: the :class:`Round` it is given, the
:class:`Editor` interface (one proposal per round, and the accounting of its model calls)
and :class:`EditorError`.

The model editors (:mod:`.editors`) and the search editor (:mod:`.search`) both build on
this; :func:`.editors.make_editor` picks one from a spec. All three names are importable
from :mod:`.editors` as well.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from kintsugi.errors import KintsugiError

from .sandbox import Sandbox


#: what a model editor hands on when the model ends its turns without submit_diff
NO_DIFF = "no diff submitted within the turn limit"


class EditorError(KintsugiError):
    exit_code = 1


@dataclass
class Round:
    """What an editor gets each round."""

    number: int
    sandbox: Sandbox
    feedback: str
    run_verifier: Callable[[], str]


class Editor:
    name = "editor"
    model: str | None = None

    def __init__(self) -> None:
        self.calls: list[dict] = []

    def propose(self, rnd: Round) -> str | dict | None:
        """One proposal (KBDiff dict, or raw text), or None when the editor has nothing more."""
        raise NotImplementedError

    def accounting(self) -> dict:
        return {
            "calls": len(self.calls),
            "prompt_tokens": sum(c.get("prompt_tokens", 0) for c in self.calls),
            "completion_tokens": sum(c.get("completion_tokens", 0) for c in self.calls),
            "cost_usd": round(sum(c.get("cost_usd", 0.0) for c in self.calls), 6),
            "per_call": self.calls,
        }
