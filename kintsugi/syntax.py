"""Parsing KB text into the IR (with every syntax error it can find, and hints), loading KBs
with includes, and the canonical formatter. The parse tree is mapped to IR nodes by
:mod:`kintsugi.to_ir`."""

from __future__ import annotations

import functools
import re
from importlib import resources
from pathlib import Path

import lark

from . import ir
from .errors import Diagnostic, KBSyntaxError, SourceCache, Span
from .to_ir import ToIR, meta_span

ENTRY_KEYWORDS = (
    "kb include source raw primitive field ground target pred relation affordance threshold "
    "type object skill operator rule monitor recovery task @"
).split()
_ENTRY_START = re.compile(r"^[ \t]*(" + "|".join(re.escape(k) for k in ENTRY_KEYWORDS) + r")\b", re.M)


@functools.lru_cache(maxsize=1)
def grammar_text() -> str:
    return resources.files("kintsugi.grammar").joinpath("kintsugi.lark").read_text(encoding="utf-8")


@functools.lru_cache(maxsize=1)
def _parser() -> lark.Lark:
    return lark.Lark(
        grammar_text(),
        parser="lalr",
        propagate_positions=True,
        maybe_placeholders=True,
        start=["start", "fragment_body", "fragment_steps", "fragment_calls"],
    )


# ------------------------------------------------------------------ syntax errors

def _expected_text(expected: set[str]) -> str:
    names = {
        "DOT": '"."',
        "COMMA": '","',
        "LPAR": '"("',
        "RPAR": '")"',
        "LBRACE": '"{"',
        "RBRACE": '"}"',
        "IF": '":-"',
        "LNAME": "a lowercase name",
        "VAR": "a variable",
        "INT": "an integer",
        "STRING": "a string",
        "CMP": "a comparison",
    }
    shown = sorted(names.get(e, e.lower().strip("_").replace("_", " ") if e.isupper() else e) for e in expected)
    if len(shown) > 8:
        shown = shown[:8] + ["..."]
    return ", ".join(shown)


def _syntax_diagnostic(file: str, text: str, err: lark.exceptions.UnexpectedInput) -> Diagnostic:
    line = getattr(err, "line", 0) or 0
    col = getattr(err, "column", 0) or 0
    if isinstance(err, lark.exceptions.UnexpectedCharacters):
        ch = text[err.pos_in_stream] if err.pos_in_stream < len(text) else "end of file"
        msg = f"unexpected character {ch!r}"
        if ch == "'":
            msg += "; strings use double quotes"
        elif ch == "?":
            msg += "; variables start with an uppercase letter, constants with a lowercase one"
        return Diagnostic("syntax", msg, Span(file, line, col, line, col + 1))
    if isinstance(err, lark.exceptions.UnexpectedEOF):
        lines = text.split("\n")  # lines as Lark counts them: only a newline ends a line
        line, col = len(lines), len(lines[-1]) + 1
        return Diagnostic("syntax", "unexpected end of file (is a final \".\" or \"}\" missing?)", Span(file, line, col, line, col + 1))
    tok = err.token  # type: ignore[attr-defined]
    value = str(tok)
    expected = getattr(err, "expected", set()) or set()
    if tok.type == "$END":
        lines = text.split("\n")
        line, col = len(lines), len(lines[-1]) + 1
        msg = "unexpected end of file"
        if "DOT" in expected:
            msg += ': an entry must end with "."'
    else:
        msg = f"unexpected {value!r}"
        if expected:
            msg += f"; expected {_expected_text(expected)}"
        if "DOT" in expected and tok.type in ENTRY_TOKEN_TYPES:
            msg = f'missing "." before {value!r}: every entry ends with "."'
        elif value in ir.KEYWORDS and "LNAME" in expected:
            msg = f"{value!r} is a reserved word and cannot be used as a name; {reserved_hint(value)}"
        elif tok.type == "VAR" and prev_is_do(text, tok):
            msg = (
                f"unexpected {value!r}: an action is lowercase (an operator, or a skill with a lowercase name); "
                f"an uppercase skill is reached through an operator: `operator {value.lower()} skill {value}.` then `do {value.lower()}`"
            )
        elif value == ":-" and "DO" in expected:
            msg = "a policy rule uses `when <guard> do <action>`, not `:-`"
    width = max(1, len(value)) if tok.type != "$END" else 1
    return Diagnostic("syntax", msg, Span(file, line, col, line, col + width))


#: names to suggest for reserved words that are also common domain words
RESERVED_ALTERNATIVES = {
    "target": ("goal", "target_obj"),
    "type": ("kind", "obj_type"),
    "object": ("item", "obj"),
    "step": ("phase", "stage"),
    "done": ("finished", "is_done"),
    "source": ("origin", "from_place"),
    "ground": ("floor", "on_floor"),
    "field": ("area", "plot"),
    "task": ("job", "goal_task"),
    "skill": ("ability", "skill_of"),
    "for": ("for_", "used_for"),
    "in": ("inside", "in_"),
    "true": ("yes", "holds"),
    "priority": ("rank", "urgency"),
    "pre": ("before", "pre_"),
    "eff": ("effect", "eff_"),
}


def reserved_hint(word: str) -> str:
    """A suggestion for a name that collides with a keyword (`target` -> `goal`, `target_obj`)."""
    alts = RESERVED_ALTERNATIVES.get(word, (f"{word}_", f"my_{word}"))
    return f"rename it, e.g. {alts[0]} or {alts[1]}"


_RESERVED_MSG = re.compile(r"name '([a-z_]+)' is a reserved word$")


def _with_reserved_hint(message: str) -> str:
    m = _RESERVED_MSG.search(message)
    return f"{message}; {reserved_hint(m.group(1))}" if m else message


def prev_is_do(text: str, tok) -> bool:
    before = text[: getattr(tok, "start_pos", 0) or 0].rstrip()
    return before.endswith(" do") or before.endswith("\tdo")


ENTRY_TOKEN_TYPES = {k.upper() for k in ENTRY_KEYWORDS if k != "@"} | {"AT", "__ANON_0"}

MAX_SYNTAX_ERRORS = 20


def _error_pos(text: str, err: lark.exceptions.UnexpectedInput) -> int:
    pos = getattr(err, "pos_in_stream", None)
    if pos is None:
        tok = getattr(err, "token", None)
        pos = getattr(tok, "start_pos", None)
    return len(text) if pos is None else pos


def _sources(file: str, text: str) -> SourceCache:
    sources = SourceCache()
    sources.add(file, text)
    return sources


def _too_deep(file: str, tree) -> Diagnostic:
    """A term nested beyond Python's recursion limit (``X + 1 + 1 + ...``): name its statement."""
    span = Span(file, 1, 1, 1, 2)
    for child in getattr(tree, "children", ()):
        try:
            ToIR(file).transform(child)
        except RecursionError:
            meta = getattr(child, "meta", None)
            if meta is not None and not getattr(meta, "empty", True):
                span = meta_span(file, meta)
            break
        except Exception:
            continue
    return Diagnostic("syntax", "expression nested too deeply; split it into several literals", span)


def parse_text(text: str, file: str = "<kb>") -> ir.Module:
    """Parse one file. Raises :class:`KBSyntaxError` with every syntax error it can find.

    After an error the parser resynchronises at the next line that starts an entry
    (the failed entry is blanked out, newlines kept so positions stay exact).
    """
    diagnostics: list[Diagnostic] = []
    work = text
    tree = None
    for _ in range(MAX_SYNTAX_ERRORS):
        try:
            tree = _parser().parse(work, start="start")
            break
        except lark.exceptions.UnexpectedInput as err:
            diagnostics.append(_syntax_diagnostic(file, text, err))
            pos = _error_pos(work, err)
            starts = [m.start() for m in _ENTRY_START.finditer(work)]
            begin = max([s for s in starts if s <= pos] or [0])
            after = [s for s in starts if s > pos]
            end = after[0] if after else len(work)
            work = work[:begin] + re.sub(r"[^\n]", " ", work[begin:end]) + work[end:]
    if diagnostics:
        sources = SourceCache()
        sources.add(file, text)
        raise KBSyntaxError(diagnostics, sources)
    assert tree is not None
    try:
        items = ToIR(file).transform(tree)
    except RecursionError:
        raise KBSyntaxError([_too_deep(file, tree)], _sources(file, text)) from None
    except lark.exceptions.VisitError as err:
        orig = err.orig_exc
        if not isinstance(orig, ValueError):
            raise
        meta = getattr(err.obj, "meta", None)
        span = meta_span(file, meta) if meta is not None else Span(file)
        sources = SourceCache()
        sources.add(file, text)
        raise KBSyntaxError([Diagnostic("syntax", _with_reserved_hint(str(orig)), span)], sources) from None
    name = None
    includes: list[ir.Include] = []
    entries: list = []
    for item in items:
        if isinstance(item, tuple) and item[0] == "header":
            name = item[1]
        elif isinstance(item, ir.Include):
            includes.append(item)
        else:
            entries.append(item)
    preamble, comments, trailing = _collect_comments(text, name is not None or bool(includes), items)
    return ir.Module(file, name, tuple(includes), tuple(entries), preamble, comments, trailing)


def _collect_comments(text: str, has_head: bool, items: list) -> tuple[tuple[str, ...], dict, tuple[str, ...]]:
    """Comment lines between statements, so the formatter can keep them.

    Only whole lines between statements are kept; a comment inside an entry is dropped
    by ``kintsugi fmt`` (documented in docs/DSL.md)."""
    lines = text.split("\n")  # as Lark counts lines (CR, form feed, U+2028 do not end one)
    spans = []
    for item in items:
        span = item.span if not isinstance(item, tuple) else None
        spans.append(span)

    def gap(start: int, end: int) -> list[str]:  # 1-based lines start..end-1
        return [lines[i - 1].rstrip() for i in range(max(1, start), min(end, len(lines) + 1)) if lines[i - 1].strip()]

    preamble: list[str] = []
    comments: dict[int, tuple[str, ...]] = {}
    prev_end = 1
    entry_index = 0
    first_entry = True
    for item, span in zip(items, spans):
        start = span.line if span is not None and span.line else None
        if isinstance(item, tuple) or isinstance(item, ir.Include):
            if start is None:  # the header carries no span: find it
                for i, l in enumerate(lines, 1):
                    if l.strip().startswith("kb ") and i >= prev_end:
                        start = i
                        break
            if start is not None:
                got = gap(prev_end, start)
                if first_entry and not preamble and entry_index == 0:
                    preamble = got
                prev_end = (span.end_line if span is not None and span.end_line else start) + 1
            continue
        if start is not None:
            got = gap(prev_end, start)
            if got:
                comments[entry_index] = tuple(got)
            prev_end = (span.end_line or start) + 1
        entry_index += 1
        first_entry = False
    trailing = tuple(gap(prev_end, len(lines) + 1))
    return tuple(preamble), comments, trailing


def parse_fragment(text: str, file: str = "<fragment>") -> list:
    """Parse DSL text holding one or more entries (a KBDiff payload)."""
    module = parse_text(text, file)
    if module.includes or module.name:
        raise KBSyntaxError([Diagnostic("syntax", "a fragment may hold entries only (no `kb` or `include`)", Span(file, 1, 1, 1, 2))])
    return list(module.entries)


def parse_part(text: str, what: str, file: str = "<payload>"):
    """Parse a fragment that is not a whole entry: ``body`` (literals), ``steps`` (task
    steps) or ``calls`` (primitive calls of a skill)."""
    start = {"body": "fragment_body", "steps": "fragment_steps", "calls": "fragment_calls"}[what]
    sources = SourceCache()
    sources.add(file, text)
    try:
        tree = _parser().parse(text, start=start)
    except lark.exceptions.UnexpectedInput as err:
        raise KBSyntaxError([_syntax_diagnostic(file, text, err)], sources) from None
    try:
        return ToIR(file).transform(tree)
    except lark.exceptions.VisitError as err:
        if not isinstance(err.orig_exc, ValueError):
            raise
        raise KBSyntaxError([Diagnostic("syntax", str(err.orig_exc), Span(file, 1, 1, 1, 2))], sources) from None


def load_modules(path: str | Path) -> list[ir.Module]:
    """Parse a root file and every file it includes (depth first, each file once)."""
    seen: dict[Path, ir.Module] = {}
    order: list[ir.Module] = []
    diagnostics: list[Diagnostic] = []
    sources = SourceCache()

    def visit(p: Path, via: ir.Include | None) -> None:
        p = p.resolve()
        if p in seen:
            return
        shown = _display(p)
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as e:
            span = via.span if via else Span(shown)
            diagnostics.append(Diagnostic("include", f"cannot read KB file {shown}: {e.strerror}", span))
            return
        sources.add(shown, text)
        try:
            module = parse_text(text, shown)
        except KBSyntaxError as err:
            diagnostics.extend(err.diagnostics)
            seen[p] = ir.Module(shown)
            return
        seen[p] = module
        for inc in module.includes:
            visit(p.parent / inc.path, inc)
        order.append(module)

    visit(Path(path), None)
    if diagnostics:
        raise KBSyntaxError(diagnostics, sources)
    return order


def _display(p: Path) -> str:
    try:
        return str(p.relative_to(Path.cwd()))
    except ValueError:
        return str(p)


def kb_from_modules(modules: list[ir.Module], name: str | None = None) -> ir.KB:
    root = modules[-1] if modules else ir.Module("<kb>")
    entries = tuple(e for m in modules for e in m.entries)
    return ir.KB(name or root.name or Path(root.file).stem, entries, tuple(m.file for m in modules))


def kb_from_text(text: str, file: str = "<kb>") -> ir.KB:
    module = parse_text(text, file)
    if module.includes:
        raise KBSyntaxError([Diagnostic("include", "includes need a file path; use load_modules()", module.includes[0].span)])
    kb = kb_from_modules([module])
    kb.texts[file] = text
    return kb


# ------------------------------------------------------------------ formatter

_ORDER_HINT = "// S0 source . L0 grounding . L1 predicates . L2 ontology . L3 operators . L4 policy . L5 monitors . L7 tasks"


def format_module(module: ir.Module) -> str:
    """Canonical text of one file: entries keep their order (order is tie-break semantics)."""
    parts: list[str] = []
    head = list(module.preamble)
    if module.name:
        head.append(f"kb {module.name}.")
    if head:
        parts.append("\n".join(head))
    if module.includes:
        parts.append("\n".join(i.dsl() for i in module.includes))
    prev_layer = None
    chunk: list[str] = []
    for i, e in enumerate(module.entries):
        text = e.dsl()
        notes = module.comments.get(i, ())
        multiline = "\n" in text
        if chunk and (e.layer != prev_layer or multiline or "\n" in chunk[-1] or notes):
            parts.append("\n".join(chunk))
            chunk = []
        chunk.extend(notes)
        chunk.append(text)
        prev_layer = e.layer
    if chunk:
        parts.append("\n".join(chunk))
    if module.trailing:
        parts.append("\n".join(module.trailing))
    return "\n\n".join(parts) + "\n"


def format_kb(kb: ir.KB) -> str:
    """Canonical text of a whole KB as one file (includes inlined)."""
    return format_module(ir.Module("<kb>", kb.name, (), kb.entries))
