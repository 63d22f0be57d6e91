"""One error hierarchy for everything a user can get wrong.

Every error that points into KB text carries a :class:`Span` and renders as

    kb/examples/kitchen.kb:12:5: error[unsafe-variable] L4.rule.Stack: variable Y ...
       12 |   rule Stack priority 50 when clear(X) do stack(X, Y).
          |                                                    ^

Exit codes (documented in the README and ``kintsugi --help``):
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

EXIT_OK = 0
EXIT_NO_ACTION = 1  # `solve` found no applicable rule (a valid answer, but not an action)
EXIT_KB_ERROR = 2  # syntax or type errors in KB text
EXIT_STATE_ERROR = 3  # a malformed state file or state facts that violate the S0/L0 signatures
EXIT_DIFF_ERROR = 4  # a KBDiff the applier refused
EXIT_DOMAIN_ERROR = 5  # unknown domain/bank, missing data, broken environment files
EXIT_USAGE = 64  # bad command line

EXIT_CODES = {
    EXIT_OK: "success",
    EXIT_NO_ACTION: "solve: no rule applies to the state (why-not information is printed)",
    EXIT_KB_ERROR: "KB syntax or type error",
    EXIT_STATE_ERROR: "malformed state or state facts that do not match the KB signatures",
    EXIT_DIFF_ERROR: "edit (KBDiff) rejected by the applier",
    EXIT_DOMAIN_ERROR: "domain error (unknown bank, missing data, broken game file)",
    EXIT_USAGE: "usage error",
}


@dataclass(frozen=True, order=True)
class Span:
    """A region of KB text: 1-based line and column, end exclusive."""

    file: str = "<kb>"
    line: int = 0
    column: int = 0
    end_line: int = 0
    end_column: int = 0

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


class KintsugiError(Exception):
    """Base class of every error Kintsugi reports to a user."""

    exit_code = EXIT_KB_ERROR


@dataclass
class Diagnostic:
    """One problem found in KB text."""

    code: str
    message: str
    span: Span | None = None
    key: str | None = None
    severity: str = "error"
    notes: list[str] = field(default_factory=list)

    def render(self, sources: "SourceCache | None" = None) -> str:
        where = f"{self.span}: " if self.span and self.span.line else ""
        key = f" {self.key}:" if self.key else ""
        lines = [f"{where}{self.severity}[{self.code}]{key} {self.message}"]
        if self.span and self.span.line and sources is not None:
            text = sources.line(self.span.file, self.span.line)
            if text is not None:
                gutter = f"{self.span.line:>5} | "
                lines.append(gutter + text)
                width = 1
                if self.span.end_line == self.span.line and self.span.end_column > self.span.column:
                    width = self.span.end_column - self.span.column
                lines.append(" " * (len(gutter) - 2) + "| " + " " * (self.span.column - 1) + "^" * width)
        for note in self.notes:
            lines.append(f"      = note: {note}")
        return "\n".join(lines)

    def as_dict(self) -> dict:
        return {
            "code": self.code,
            "severity": self.severity,
            "message": self.message,
            "key": self.key,
            "file": self.span.file if self.span else None,
            "line": self.span.line if self.span else None,
            "column": self.span.column if self.span else None,
            "notes": list(self.notes),
        }


class SourceCache:
    """Text of KB files by name, for rendering source lines under diagnostics."""

    def __init__(self) -> None:
        self._texts: dict[str, list[str]] = {}

    def add(self, name: str, text: str) -> None:
        self._texts[name] = text.splitlines()

    def line(self, name: str, line: int) -> str | None:
        lines = self._texts.get(name)
        if lines is None:
            try:
                lines = Path(name).read_text(encoding="utf-8").splitlines()
            except OSError:
                return None
            self._texts[name] = lines
        if 1 <= line <= len(lines):
            return lines[line - 1]
        return None


class KBError(KintsugiError):
    """Syntax or type errors in KB text; holds every diagnostic found in one run."""

    exit_code = EXIT_KB_ERROR

    def __init__(self, diagnostics: list[Diagnostic], sources: SourceCache | None = None):
        self.diagnostics = sorted(
            diagnostics, key=lambda d: (d.span or Span(), d.code, d.message)
        )
        self.sources = sources
        super().__init__(self.render())

    def render(self) -> str:
        errors = [d for d in self.diagnostics if d.severity == "error"]
        body = "\n".join(d.render(self.sources) for d in self.diagnostics)
        return f"{body}\n{len(errors)} error(s)" if errors else body


class KBSyntaxError(KBError):
    """The text does not parse."""


class KBTypeError(KBError):
    """The text parses but the checker rejects it."""


class StateError(KintsugiError):
    """A state (set of S0/L0 facts) that is malformed or does not match the KB's signatures."""

    exit_code = EXIT_STATE_ERROR


class DiffError(KintsugiError):
    """A KBDiff the applier refuses; the message is meant to be fed back to an editor."""

    exit_code = EXIT_DIFF_ERROR

    def __init__(self, message: str, *, reason: str = "apply_failed", diagnostics: list[Diagnostic] | None = None):
        self.reason = reason
        self.diagnostics = diagnostics or []
        super().__init__(message)


class DomainError(KintsugiError):
    """Unknown domain or bank, missing benchmark data, a broken environment file."""

    exit_code = EXIT_DOMAIN_ERROR


class EngineError(KintsugiError):
    """clingo rejected a compiled program (a bug in the compiler if the checker passed)."""

    exit_code = EXIT_KB_ERROR


class UsageError(KintsugiError):
    """A command line that asks for something inconsistent (argparse catches the rest)."""

    exit_code = EXIT_USAGE


class BudgetError(EngineError):
    """A decision or an episode ran past its budget (grounding wall time or memory, episode wall time).

    ``budget`` says which one (``grounding_wall``, ``grounding_memory``, ``episode_wall``);
    ``entries`` names the KB entries that can make the grounder grow without bound."""

    def __init__(self, message: str, *, budget: str, entries: tuple[str, ...] = ()):
        self.budget = budget
        self.entries = tuple(entries)
        super().__init__(message)

    def __reduce__(self):
        return (_budget_error, (str(self), self.budget, self.entries))


def _budget_error(message: str, budget: str, entries: tuple[str, ...]) -> "BudgetError":
    return BudgetError(message, budget=budget, entries=entries)
