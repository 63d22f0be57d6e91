"""Lark's parse tree of a KB (or of a fragment) turned into the IR (:mod:`kintsugi.ir`).

:mod:`kintsugi.syntax` parses the text and reports syntax errors; this module only maps
each grammar rule (grammar/kintsugi.lark) to its IR node, with source spans. A
``ValueError`` from an IR constructor (a reserved word used as a name, ...) surfaces as
a syntax diagnostic there.
"""

from __future__ import annotations

import re

from lark import Token, Transformer, v_args

from . import ir
from .errors import Span


def meta_span(file: str, meta) -> Span:
    if getattr(meta, "empty", True):
        return Span(file)
    return Span(file, meta.line, meta.column, meta.end_line, meta.end_column)


def _tok_span(file: str, tok: Token) -> Span:
    return Span(file, tok.line or 0, tok.column or 0, tok.end_line or 0, tok.end_column or 0)


def _unquote(s: str) -> str:
    body = s[1:-1]
    return re.sub(r"\\(.)", lambda m: "\n" if m.group(1) == "n" else m.group(1), body)


class ToIR(Transformer):
    """Lark tree -> IR. Constructor ValueErrors become syntax diagnostics."""

    def __init__(self, file: str):
        super().__init__(visit_tokens=True)
        self.file = file

    # tokens ---------------------------------------------------------
    def INT(self, tok):
        return tok

    # helpers
    def _sp(self, meta):
        return meta_span(self.file, meta)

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
