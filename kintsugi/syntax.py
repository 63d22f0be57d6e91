"""Parsing KB text into the IR, loading KBs with includes, and the canonical formatter."""

from __future__ import annotations

import functools
import re
from importlib import resources
from pathlib import Path

import lark
from lark import Token, Transformer, v_args

from . import ir
from .errors import Diagnostic, KBSyntaxError, SourceCache, Span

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


def _span(file: str, meta) -> Span:
    if getattr(meta, "empty", True):
        return Span(file)
    return Span(file, meta.line, meta.column, meta.end_line, meta.end_column)


def _tok_span(file: str, tok: Token) -> Span:
    return Span(file, tok.line or 0, tok.column or 0, tok.end_line or 0, tok.end_column or 0)


def _unquote(s: str) -> str:
    body = s[1:-1]
    return re.sub(r"\\(.)", lambda m: "\n" if m.group(1) == "n" else m.group(1), body)


class _ToIR(Transformer):
    """Lark tree -> IR. Constructor ValueErrors become syntax diagnostics."""

    def __init__(self, file: str):
        super().__init__(visit_tokens=True)
        self.file = file

    # tokens ---------------------------------------------------------
    def INT(self, tok):
        return tok

    # helpers
    def _sp(self, meta):
        return _span(self.file, meta)

    # names
    def lname(self, items):
        return items[0]

    def name(self, items):
        return items[0]

    def type_ref(self, items):
        return str(items[0])

    def signature(self, items):
        return tuple(i for i in items if i is not None)

    @v_args(meta=True)
    def param(self, meta, items):
        return ir.Param(str(items[0]), items[1], span=self._sp(meta))

    def params(self, items):
        return tuple(i for i in items if i is not None)

    def signed_int(self, items):
        return int(items[0])

    def neg_int(self, items):
        return -int(items[0])

    # terms ------------------------------------------------------------
    def var(self, items):
        return ir.Var(str(items[0]), span=_tok_span(self.file, items[0]))

    def int_term(self, items):
        return ir.Int(int(items[0]), span=_tok_span(self.file, items[0]))

    def str_term(self, items):
        return ir.Str(_unquote(str(items[0])), span=_tok_span(self.file, items[0]))

    def const(self, items):
        return ir.Const(str(items[0]), span=_tok_span(self.file, items[0]))

    @v_args(meta=True)
    def func(self, meta, items):
        return ir.Func(str(items[0]), tuple(items[1:]), span=self._sp(meta))

    @v_args(meta=True)
    def aggregate(self, meta, items):
        return ir.Aggregate(str(items[0]), items[1], items[2], span=self._sp(meta))

    def term_tuple(self, items):
        return tuple(items)

    def _bin(op):  # noqa: N805
        @v_args(meta=True)
        def f(self, meta, items):
            return ir.BinOp(op, items[0], items[1], span=self._sp(meta))

        return f

    add = _bin("+")
    sub = _bin("-")
    mul = _bin("*")
    div = _bin("/")
    mod = _bin("\\")

    @v_args(meta=True)
    def neg(self, meta, items):
        t = items[0]
        if isinstance(t, ir.Int):
            return ir.Int(-t.value, span=self._sp(meta))
        return ir.Neg(t, span=self._sp(meta))

    # literals -----------------------------------------------------------
    @v_args(meta=True)
    def atom(self, meta, items):
        args = tuple(i for i in items[1:] if i is not None)
        return ir.Atom(str(items[0]), args, span=self._sp(meta))

    @v_args(meta=True)
    def pos_lit(self, meta, items):
        return ir.AtomLit(items[0], span=self._sp(meta))

    @v_args(meta=True)
    def neg_lit(self, meta, items):
        return ir.AtomLit(items[0], negated=True, span=self._sp(meta))

    @v_args(meta=True)
    def prev_lit(self, meta, items):
        return ir.AtomLit(items[0], prev=True, span=self._sp(meta))

    @v_args(meta=True)
    def neg_prev_lit(self, meta, items):
        return ir.AtomLit(items[0], negated=True, prev=True, span=self._sp(meta))

    @v_args(meta=True)
    def cmp_lit(self, meta, items):
        return ir.Cmp(str(items[1]), items[0], items[2], span=self._sp(meta))

    @v_args(meta=True)
    def true_lit(self, meta, items):
        return ir.TrueLit(span=self._sp(meta))

    def body(self, items):
        return tuple(items)

    @v_args(meta=True)
    def clause(self, meta, items):
        return ir.Clause(items[0], items[1] or (), span=self._sp(meta))

    def clause_block(self, items):
        return tuple(items)

    # entries ------------------------------------------------------------
    def header(self, items):
        return ("header", str(items[0]))

    @v_args(meta=True)
    def include(self, meta, items):
        return ir.Include(_unquote(str(items[0])), span=self._sp(meta))

    @v_args(meta=True)
    def annotation(self, meta, items):
        args = []
        for a in items[1:]:
            if a is None:
                continue
            if isinstance(a, Token) and a.type == "STRING":
                args.append(_unquote(str(a)))
            elif isinstance(a, Token) and a.type == "INT":
                args.append(int(a))
            else:
                args.append(str(a))
        return ir.Annotation(str(items[0]), tuple(args), span=self._sp(meta))

    @v_args(meta=True)
    def entry(self, meta, items):
        *annotations, entry = items
        if annotations:
            from dataclasses import replace

            entry = replace(entry, annotations=tuple(annotations), span=self._sp(meta))
        return entry

    @staticmethod
    def _doc(tok):
        return _unquote(str(tok)) if tok is not None else ""

    @v_args(meta=True)
    def source(self, meta, items):
        return ir.Source(str(items[0]), self._doc(items[1]), span=self._sp(meta))

    @v_args(meta=True)
    def raw(self, meta, items):
        return ir.Raw(str(items[0]), items[1], self._doc(items[2]), span=self._sp(meta))

    @v_args(meta=True)
    def primitive(self, meta, items):
        return ir.Primitive(str(items[0]), items[1], self._doc(items[2]), span=self._sp(meta))

    def _relation(kind):  # noqa: N805
        @v_args(meta=True)
        def f(self, meta, items):
            return ir.Relation(str(items[0]), rkind=kind, types=items[1], clauses=items[2], span=self._sp(meta))

        return f

    field_def = _relation("field")
    ground_def = _relation("ground")
    target_def = _relation("target")
    pred_def = _relation("pred")
    relation_def = _relation("relation")
    affordance_def = _relation("affordance")

    @staticmethod
    def _expect(tok, op: str, where: str) -> None:
        if tok is not None and str(tok) != op:
            raise ValueError(f"{where} is written with {op!r}, not {str(tok)!r}")

    @v_args(meta=True)
    def threshold(self, meta, items):
        self._expect(items[1], "=", "a threshold `threshold name = value in [lo, hi]`")
        return ir.Threshold(str(items[0]), items[2], items[3], items[4], span=self._sp(meta))

    @v_args(meta=True)
    def type_def(self, meta, items):
        self._expect(items[1], "<", "a subtype `type name < parent`")
        parent = str(items[2]) if items[2] is not None else None
        return ir.TypeDef(str(items[0]), parent, self._doc(items[3]), span=self._sp(meta))

    @v_args(meta=True)
    def object_def(self, meta, items):
        return ir.ObjectDef(str(items[0]), str(items[1]), span=self._sp(meta))

    @v_args(meta=True)
    def prim_call(self, meta, items):
        return ir.PrimCall(str(items[0]), tuple(i for i in items[1:] if i is not None), span=self._sp(meta))

    @v_args(meta=True)
    def skill_def(self, meta, items):
        self._expect(items[2], "=", "a skill binding `skill NAME(params) = prim(...)`")
        return ir.Skill(str(items[0]), items[1], tuple(items[3:]), span=self._sp(meta))

    def op_pre(self, items):
        return ("pre", items[0])

    def op_eff(self, items):
        return ("eff", items[0])

    def op_skill(self, items):
        return ("skill", str(items[0]), items[1])

    @v_args(meta=True)
    def operator_def(self, meta, items):
        name, params, pre, eff, skill = items
        return ir.Operator(
            str(name),
            params,
            pre[1] if pre else (),
            eff[1] if eff else (),
            skill[1],
            skill[2],
            span=self._sp(meta),
        )

    def call_args(self, items):
        return tuple(i for i in items if i is not None)

    @v_args(meta=True)
    def action(self, meta, items):
        return ir.Action(str(items[0]), items[1], span=self._sp(meta))

    def when(self, items):
        return items[0]

    def priority(self, items):
        return items[0]

    @v_args(meta=True)
    def rule_def(self, meta, items):
        return ir.Rule(str(items[0]), items[1], items[2] or (), items[3], span=self._sp(meta))

    def recover_rule(self, items):
        return ("rule", str(items[0]))

    def recover_action(self, items):
        return ("action", items[0])

    def protect(self, items):
        return tuple(str(i) for i in items)

    @v_args(meta=True)
    def monitor_def(self, meta, items):
        name, prio, trigger, target, protect = items
        return ir.Monitor(
            str(name),
            prio,
            trigger,
            target[1] if target[0] == "rule" else None,
            target[1] if target[0] == "action" else None,
            protect or (),
            span=self._sp(meta),
        )

    @v_args(meta=True)
    def recovery_def(self, meta, items):
        return ir.Recovery(str(items[0]), str(items[1]), items[2], items[3] or (), items[4], span=self._sp(meta))

    def step_rule(self, items):
        return ("rule", str(items[0]))

    def step_action(self, items):
        return ("action", items[0])

    @v_args(meta=True)
    def task_step(self, meta, items):
        name, target, until = items
        return ir.Step(
            str(name),
            target[1] if target[0] == "rule" else None,
            target[1] if target[0] == "action" else None,
            until or (),
            span=self._sp(meta),
        )

    @v_args(meta=True)
    def task_def(self, meta, items):
        name, params, prio, when, *rest = items
        steps, done = tuple(rest[:-1]), rest[-1]
        return ir.Task(str(name), params, prio, when, steps, done, span=self._sp(meta))

    def start(self, items):
        return list(items)

    def fragment_body(self, items):
        return items[0]

    def fragment_steps(self, items):
        return tuple(items)

    def fragment_calls(self, items):
        return tuple(items)


# ------------------------------------------------------------------ syntax errors

_HINTS = [
    (re.compile(r"^\s*(if|when)\b"), "an L4 rule is written `rule Name priority N when <guard> do <action>.`"),
]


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
            _ToIR(file).transform(child)
        except RecursionError:
            meta = getattr(child, "meta", None)
            if meta is not None and not getattr(meta, "empty", True):
                span = _span(file, meta)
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
        items = _ToIR(file).transform(tree)
    except RecursionError:
        raise KBSyntaxError([_too_deep(file, tree)], _sources(file, text)) from None
    except lark.exceptions.VisitError as err:
        orig = err.orig_exc
        if not isinstance(orig, ValueError):
            raise
        meta = getattr(err.obj, "meta", None)
        span = _span(file, meta) if meta is not None else Span(file)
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
        return _ToIR(file).transform(tree)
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
