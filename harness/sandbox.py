"""The editor's sandbox: one run directory and the only tools that may touch it.

    RUN_DIR/
      kb/active.kb          the KB being edited (canonical text; changes only through the gate)
      notes.md              the editor's notes (append only)
      verify_command.txt    the exact verifier command
      context/              read-only mirror: grammar, operation vocabulary + JSON Schema,
                            the domain's S0 contract, the predicates and skills that exist
      summaries/            compact failure summaries written by the loop (read-only to the editor)
      ledger.sqlite, manifest.json, tool_log.jsonl, ...   outputs (not readable by the editor)

Nothing else of the repository is mirrored: no accepted/production KBs of the domain, no
result folders. Every tool call is logged; refused calls are logged with the reason.
Observations and traces that appear in tool results are data: they cannot widen the tools.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Callable

from kintsugi import ir
from kintsugi.edits import OPERATIONS, diff_schema
from kintsugi.syntax import format_kb, grammar_text

READABLE = ("kb/", "context/", "summaries/", "notes.md", "verify_command.txt")
MAX_READ = 60_000
MAX_NOTE = 8_000

TOOLS: list[dict] = [
    {
        "type": "function",
        "function": {
            "name": "read_file",
            "description": "Read a text file inside the run directory (kb/, context/, summaries/, notes.md, verify_command.txt).",
            "parameters": {"type": "object", "properties": {"path": {"type": "string", "description": "path relative to the run directory"}}, "required": ["path"]},
        },
    },
    {
        "type": "function",
        "function": {
            "name": "append_notes",
            "description": "Append text to notes.md (your diagnosis: what failed, which rule fired, what was missing, which layer owns it).",
            "parameters": {"type": "object", "properties": {"text": {"type": "string"}}, "required": ["text"]},
        },
    },
    {
        "type": "function",
        "function": {
            "name": "run_verifier",
            "description": "Run the verifier on the current KB over the focused bank; returns the compact summary and sampled failure traces.",
            "parameters": {"type": "object", "properties": {}},
        },
    },
    {
        "type": "function",
        "function": {
            "name": "submit_diff",
            "description": "Submit exactly one KBDiff (see context/kbdiff.schema.json). Ends your turn; the gate decides.",
            "parameters": {"type": "object", "properties": {"diff": {"type": "object", "description": "the KBDiff JSON object"}}, "required": ["diff"]},
        },
    },
]
TOOL_NAMES = {t["function"]["name"] for t in TOOLS}


class Refused(Exception):
    """A tool call outside the sandbox's rules."""


class Sandbox:
    def __init__(self, root: str | Path):
        self.root = Path(root).resolve()
        self.log_path = self.root / "tool_log.jsonl"

    @property
    def kb_path(self) -> Path:
        return self.root / "kb" / "active.kb"

    # ------------------------------------------------------------ setup
    @classmethod
    def create(cls, root: str | Path, kb: ir.KB, *, contract: str, verify_command: str) -> "Sandbox":
        box = cls(root)
        for sub in ("kb", "context", "summaries"):
            (box.root / sub).mkdir(parents=True, exist_ok=True)
        box.kb_path.write_text(format_kb(kb), encoding="utf-8")
        notes = box.root / "notes.md"
        if not notes.exists():
            notes.write_text("# Editor notes\n", encoding="utf-8")
        (box.root / "verify_command.txt").write_text(verify_command + "\n", encoding="utf-8")
        ctx = box.root / "context"
        (ctx / "grammar.lark").write_text(grammar_text(), encoding="utf-8")
        (ctx / "kbdiff.schema.json").write_text(json.dumps(diff_schema(), indent=2) + "\n", encoding="utf-8")
        ops = "\n".join(f"- `{op}` (layers {', '.join(layers)}): {doc}" for op, (layers, doc) in OPERATIONS.items())
        (ctx / "operations.md").write_text("# KBDiff operations\n\n" + ops + "\n", encoding="utf-8")
        (ctx / "contract.kb").write_text(contract, encoding="utf-8")
        box.write_vocabulary(kb)
        return box

    def write_vocabulary(self, kb: ir.KB) -> None:
        """context/vocabulary.md: the predicates, skills and operators that exist now."""
        lines = ["# Vocabulary of the active KB", ""]
        for e in kb.entries:
            if isinstance(e, (ir.Raw, ir.Relation)):
                lines.append(f"- predicate `{e.name}({', '.join(e.types)})` [{e.key}]")
            elif isinstance(e, (ir.Skill, ir.Operator)):
                lines.append(f"- {e.kind} `{e.name}({', '.join(p.dsl() for p in e.params)})` [{e.key}]")
            elif isinstance(e, ir.Primitive):
                lines.append(f"- primitive `{e.name}({', '.join(e.types)})` [{e.key}]")
            elif isinstance(e, ir.Threshold):
                lines.append(f"- threshold `{e.name} = {e.value} in [{e.lo}, {e.hi}]` [{e.key}]")
        (self.root / "context" / "vocabulary.md").write_text("\n".join(lines) + "\n", encoding="utf-8")

    # ------------------------------------------------------------ tools
    def log(self, **record: Any) -> None:
        record["t"] = round(time.time(), 3)
        with open(self.log_path, "a", encoding="utf-8") as f:
            f.write(json.dumps(record, sort_keys=True, default=str) + "\n")

    def resolve(self, path: str) -> Path:
        if not isinstance(path, str) or not path or "\x00" in path:
            raise Refused("a path is a non-empty string")
        p = Path(path)
        if p.is_absolute():
            raise Refused(f"absolute paths are outside the sandbox: {path}")
        full = (self.root / p).resolve()
        try:
            rel = full.relative_to(self.root).as_posix()
        except ValueError:
            raise Refused(f"{path} is outside the run directory") from None
        if not any(rel == r or (r.endswith("/") and rel.startswith(r)) for r in READABLE):
            raise Refused(f"{path} is not readable from the sandbox (readable: {', '.join(READABLE)})")
        return full

    def read_file(self, path: str) -> str:
        full = self.resolve(path)
        if not full.is_file():
            raise Refused(f"no such file in the sandbox: {path}")
        text = full.read_text(encoding="utf-8", errors="replace")
        return text if len(text) <= MAX_READ else text[:MAX_READ] + f"\n... [truncated at {MAX_READ} characters]"

    def append_notes(self, text: str) -> str:
        if not isinstance(text, str):
            raise Refused("notes are text")
        text = text[:MAX_NOTE]
        with open(self.root / "notes.md", "a", encoding="utf-8") as f:
            f.write("\n" + text.rstrip() + "\n")
        return "appended"

    def call(self, name: str, args: Any, handlers: dict[str, Callable[..., str]]) -> str:
        """Dispatch one tool call; anything not allowed is refused and logged."""
        if name not in TOOL_NAMES:
            self.log(tool=name, args=args, refused=f"unknown tool {name!r}")
            return f"refused: there is no tool {name!r}; tools: {', '.join(sorted(TOOL_NAMES))}"
        if not isinstance(args, dict):
            self.log(tool=name, args=args, refused="arguments are not an object")
            return "refused: tool arguments must be a JSON object"
        try:
            if name == "read_file":
                out = self.read_file(args.get("path"))  # type: ignore[arg-type]
            elif name == "append_notes":
                out = self.append_notes(args.get("text"))  # type: ignore[arg-type]
            else:
                out = handlers[name](**args)
        except Refused as e:
            self.log(tool=name, args=args, refused=str(e))
            return f"refused: {e}"
        except TypeError as e:
            self.log(tool=name, args=args, refused=f"bad arguments: {e}")
            return f"refused: bad arguments for {name}: {e}"
        self.log(tool=name, args=args, ok=True, chars=len(out))
        return out
