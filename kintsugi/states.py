"""State files: reading (JSON or ASP facts, a path or ``-`` for stdin), checking constants
against a KB's declared objects, and writing the next step's state.

The format is documented in docs/STATE.md (its examples run as tests).
"""

from __future__ import annotations

import difflib
import json
import re
import sys
from pathlib import Path

import clingo
import clingo.ast

from .errors import StateError
from .facts import State, fact_to_asp, symbol_to_fact

#: top-level keys of a JSON state; ``decision`` (written by ``run --save-states``) and
#: ``note`` are informational and ignored when the state is read
JSON_KEYS = ("facts", "prev", "decision", "note")


def did_you_mean(name: str, pool, n: int = 3) -> str:
    """`` (did you mean: a, b?)`` for the closest names of ``pool`` (case-insensitive), or ``""``."""
    pool = sorted(set(pool))
    lower = {p.lower(): p for p in pool}
    close = difflib.get_close_matches(name.lower(), list(lower), n=n, cutoff=0.6)
    return f" (did you mean: {', '.join(lower[c] for c in close)}?)" if close else ""


def read_text(path: str | Path) -> tuple[str, str]:
    """The text of a state file and the name to show in messages; ``-`` reads stdin."""
    if str(path) == "-":
        return sys.stdin.read(), "<stdin>"
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8"), str(path)
    except OSError as e:
        raise StateError(f"cannot read state file {path}: {e.strerror}") from None
    except UnicodeDecodeError as e:
        raise StateError(f"cannot read state file {path}: not UTF-8 text ({e.reason})") from None


def load_state(path: str | Path):
    """Read a state: JSON ``{"facts": [[pred, args...]], "prev": [...]}`` or ASP facts."""
    text, name = read_text(path)
    if str(path).endswith(".json") or text.lstrip().startswith("{"):
        return parse_json_state(text, name)
    return parse_asp_state(text, name)


def parse_json_state(text: str, name: str = "<state>"):
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise StateError(f"{name}:{e.lineno}:{e.colno}: invalid JSON: {e.msg}") from None
    if not isinstance(data, dict):
        raise StateError(f'{name}: a JSON state is an object {{"facts": [[pred, args...], ...], "prev": [...]}}')
    for k in data:
        if k not in JSON_KEYS:
            raise StateError(f"{name}: unknown key {k!r} in a JSON state (keys: {', '.join(JSON_KEYS)}){did_you_mean(k, JSON_KEYS)}")
    out = {}
    for part in ("facts", "prev"):
        entries = data.get(part, [])
        if not isinstance(entries, list):
            raise StateError(f"{name}: {part!r} is a list of [predicate, args...], got {type(entries).__name__}")
        for i, f in enumerate(entries):
            if isinstance(f, str):
                raise StateError(f"{name}: {part}[{i}] is {f!r}: a fact is a list, write [{json.dumps(f)}] for a fact with no arguments")
            if not isinstance(f, list) or not f or not isinstance(f[0], str):
                raise StateError(f"{name}: {part}[{i}]: every entry of {part!r} is [predicate, args...], got {json.dumps(f)}")
            for v in f[1:]:
                _check_value(v, f"{name}: {part}[{i}] {json.dumps(f)}")
        out[part] = [tuple(f) for f in entries]
    return State.of(out["facts"], out["prev"])


def _check_value(v, where: str) -> None:
    if isinstance(v, bool) or v is None or isinstance(v, (float, dict)):
        raise StateError(f"{where}: argument {json.dumps(v)} is not a fact argument (use an int, a string or [name, args...])")
    if isinstance(v, list):
        if not v or not isinstance(v[0], str):
            raise StateError(f"{where}: a compound argument is [name, args...], got {json.dumps(v)}")
        for x in v[1:]:
            _check_value(x, where)


_LOC = re.compile(r"^<[a-z]+>:(\d+):(\d+)(?:-(\d+))?(?::(\d+))?:\s*(.*)$")


def parse_asp_state(text: str, name: str = "<state>"):
    """ASP facts (``at(kitchen). prev(did(go(kitchen))).``); errors carry ``name:line:col``."""
    messages: list[str] = []

    def log(code, msg):
        messages.append(msg)

    statements: list = []
    try:
        clingo.ast.parse_string(text, statements.append, logger=log)
    except RuntimeError:
        raise StateError(_asp_error(name, messages, text)) from None
    for stm in statements:
        if stm.ast_type == clingo.ast.ASTType.Program or stm.ast_type.name == "Comment":
            continue
        loc = f"{name}:{stm.location.begin.line}:{stm.location.begin.column}"
        if stm.ast_type != clingo.ast.ASTType.Rule or len(stm.body) > 0:
            raise StateError(f"{loc}: a state holds facts only, not `{stm}`")
        head = stm.head
        if head.ast_type != clingo.ast.ASTType.Literal or head.sign != clingo.ast.Sign.NoSign:
            raise StateError(f"{loc}: a state holds plain facts only, not `{stm}`")
        if _has_variable(head):
            raise StateError(f"{loc}: a state fact is ground (no variables): `{stm}`")
    symbols: list[clingo.Symbol] = []
    try:
        ctl = clingo.Control(["--warn=none"], logger=log)
        ctl.add("base", [], text)
        ctl.ground([("base", [])])
    except RuntimeError:
        raise StateError(_asp_error(name, messages, text)) from None
    for a in ctl.symbolic_atoms:
        symbols.append(a.symbol)
    facts, prev = [], []
    for s in sorted(symbols):
        if s.name == "prev" and len(s.arguments) == 1:
            prev.append(symbol_to_fact(s.arguments[0]))
        else:
            facts.append(symbol_to_fact(s))
    return State.of(facts, prev)


def _has_variable(node) -> bool:
    found = []

    class V(clingo.ast.Transformer):
        def visit_Variable(self, n):  # noqa: N802
            found.append(n)
            return n

    V()(node)
    return bool(found)


def _asp_error(name: str, messages: list[str], text: str) -> str:
    for m in messages:
        first = m.strip().split("\n")[0]
        hit = _LOC.match(first)
        if hit:
            line, col, msg = int(hit.group(1)), int(hit.group(2)), hit.group(5)
            msg = msg.replace("error: ", "").replace("syntax error, ", "")
            src = text.split("\n")[line - 1] if 0 < line <= text.count("\n") + 1 else ""
            caret = f"\n   {line:>3} | {src}\n       | {' ' * (col - 1)}^" if src else ""
            before = [x for x in text.split("\n")[: line - 1] if x.strip() and not x.strip().startswith("%")]
            if before and not before[-1].rstrip().endswith(".") and col <= len(src) - len(src.lstrip()) + 1:
                msg += f' (is the "." at the end of line {text.split(chr(10))[: line - 1].index(before[-1]) + 1} missing?)'
            return f"{name}:{line}:{col}: not valid ASP facts: {msg}{caret}"
    return f"{name}: not valid ASP facts ({'; '.join(m.strip() for m in messages) or 'parse error'})"


# ------------------------------------------------------------------ against a KB


def check_constants(checked, state) -> None:
    """Every symbol argument of a declared type with declared objects must be one of them
    (or of a subtype's). Types without declared objects are open: any constant is accepted."""
    objects: dict[str, set[str]] = {}
    for obj, typ in checked.objects.items():
        t = typ
        seen = set()
        while t is not None and t not in seen:  # an object of a subtype is also one of its parents
            seen.add(t)
            objects.setdefault(t, set()).add(obj)
            t = checked.types.get(t)
    sigs = checked.signatures
    for part, facts in (("state fact", state.facts), ("previous-step fact", state.prev)):
        for f in facts:
            sig = sigs.get(f[0])
            if sig is None:
                continue
            for i, (v, t) in enumerate(zip(f[1:], sig.types), 1):
                pool = objects.get(t)
                if not pool or not isinstance(v, str):
                    continue
                if v not in pool:
                    quoted = " (a string: constants start with a lowercase letter)" if not re.match(r"[a-z]", v) else ""
                    raise StateError(
                        f"{part} {fact_to_asp(f)}: argument {i} {v!r} is not a declared {t}{quoted}; "
                        f"the {t} objects are {', '.join(sorted(pool))}{did_you_mean(v, pool)}"
                    )


def next_state(state, decision) -> dict:
    """The state the next step starts from: this step's facts (to be replaced by what the
    environment reports next) and, as ``prev``, the fields this decision persisted."""
    out = {"facts": [list(f) for f in state.facts], "prev": [_listify(f) for f in decision.fields]}
    out["decision"] = {"status": decision.status, "action": decision.action, "rule_key": decision.rule_key}
    return out


def dumps_state(data: dict) -> str:
    """A JSON state with one fact per line (diffs and hand edits stay readable)."""
    out = ["{"]
    keys = [k for k in JSON_KEYS if k in data]
    for i, k in enumerate(keys):
        comma = "," if i < len(keys) - 1 else ""
        v = data[k]
        if isinstance(v, list):
            if not v:
                out.append(f'  "{k}": []{comma}')
                continue
            out.append(f'  "{k}": [')
            out += [f"    {json.dumps(f, ensure_ascii=False)}{',' if j < len(v) - 1 else ''}" for j, f in enumerate(v)]
            out.append(f"  ]{comma}")
        else:
            out.append(f'  "{k}": {json.dumps(v, ensure_ascii=False, sort_keys=True)}{comma}')
    out.append("}")
    return "\n".join(out) + "\n"


def _listify(f):
    return [_listify(x) if isinstance(x, tuple) else x for x in f]
