"""Subcommands that read one KB: ``check``, ``fmt``, ``compile``, ``solve``."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from . import errors
from .errors import KintsugiError  # noqa: F401  (re-exported for callers)


def _load(path: str):
    from .checker import check
    from .syntax import kb_from_modules, load_modules

    kb = kb_from_modules(load_modules(path))
    return check(kb)


def _check_provenance(kb, ledger_path: str) -> None:
    """Every ``@prov("ledger:<id>")`` stamp must name an accepted proposal of the ledger."""
    from .ledger import Ledger
    from .provenance import raise_if_unknown

    if not Path(ledger_path).is_file():
        raise errors.DomainError(f"no ledger at {ledger_path}")
    ledger = Ledger(ledger_path)
    try:
        raise_if_unknown(kb, ledger)
    finally:
        ledger.close()


def cmd_check(args) -> int:
    from .errors import KBError

    try:
        checked = _load(args.kb)
        if getattr(args, "ledger", None):
            _check_provenance(checked.kb, args.ledger)
    except KBError as e:
        if args.format == "json":
            print(json.dumps({"ok": False, "diagnostics": [d.as_dict() for d in e.diagnostics]}, indent=2))
        elif args.format == "gnu":
            for d in e.diagnostics:
                print(gnu_line(d))
        else:
            print(e.render(), file=sys.stderr)
        return e.exit_code
    kb = checked.kb
    layers: dict[str, int] = {}
    for e in kb.entries:
        layers[e.layer] = layers.get(e.layer, 0) + 1
    if args.format == "gnu":
        for w in checked.warnings:
            print(gnu_line(w))
        return 0
    if args.format == "json":
        print(json.dumps({"ok": True, "kb": kb.name, "entries": len(kb.entries), "layers": layers, "diagnostics": [d.as_dict() for d in checked.warnings]}, indent=2))
    else:
        for w in checked.warnings:
            print(w.render(_sources()), file=sys.stderr)
        summary = ", ".join(f"{k} {v}" for k, v in sorted(layers.items()))
        print(f"ok: {kb.name}: {len(kb.entries)} entries ({summary}) in {len(kb.files)} file(s)")
    return 0


def gnu_line(d) -> str:
    """``file:line:col: severity: message [code]`` (GNU style, read by editors and CI problem matchers)."""
    sev = d.severity if d.severity in ("error", "warning", "note") else "error"
    where = f"{d.span.file}:{d.span.line}:{max(1, d.span.column)}" if d.span and d.span.line else (d.span.file if d.span else "kintsugi")
    key = f"{d.key}: " if d.key else ""
    notes = "".join(f"; note: {n}" for n in d.notes)
    message = " ".join(f"{key}{d.message}{notes}".split())
    return f"{where}: {sev}: {message} [{d.code}]"


def _sources():
    from .errors import SourceCache

    return SourceCache()


def cmd_fmt(args) -> int:
    """Print, check (--check: exit 1 if a file would change) or rewrite (--write) KB files.

    Every file is looked at even when one does not parse (pre-commit passes many at once);
    a file that does not parse or cannot be read makes the exit code 2."""
    from .errors import KBError
    from .syntax import format_module, parse_text

    status = 0
    broken = False
    for path in args.files:
        p = Path(path)
        try:
            try:
                text = p.read_text(encoding="utf-8")
            except (OSError, UnicodeDecodeError) as e:
                why = getattr(e, "strerror", None) or str(e)
                raise errors.KBSyntaxError([errors.Diagnostic("include", f"cannot read {path}: {why}", errors.Span(path))])
            out = format_module(parse_text(text, path))
        except KBError as e:
            print(e.render(), file=sys.stderr)
            broken = True
            continue
        if args.check:
            if out != text:
                print(f"would reformat {path}", file=sys.stderr)
                status = 1
        elif args.write:
            if out != text:
                tmp = p.with_name(p.name + ".tmp")
                tmp.write_text(out, encoding="utf-8")
                os.replace(tmp, p)
                print(f"reformatted {path}", file=sys.stderr)
        else:
            sys.stdout.write(out)
    return errors.EXIT_KB_ERROR if broken else status


def cmd_compile(args) -> int:
    from .compiler import compile_kb

    checked = _load(args.kb)
    prog = compile_kb(checked)
    sys.stdout.write(prog.asp(annotate=not args.plain))
    return 0


def cmd_solve(args) -> int:
    from .engine import Engine
    from .states import check_constants, dumps_state, load_state, next_state

    checked = _load(args.kb)
    engine = Engine(checked)
    state = load_state(args.state)
    check_constants(checked, state)
    if args.explain:
        return _solve_explain(args, engine, state)
    if args.compare:
        return _solve_compare(args, engine, state)
    from .budgets import DEFAULT_BUDGETS, call_guarded

    decision = call_guarded(engine, DEFAULT_BUDGETS, lambda: engine.decide(state, why_not=args.why_not))
    if args.emit_next_state:
        text = dumps_state(next_state(state, decision))
        if args.emit_next_state == "-":
            sys.stdout.write(text)
            return 0 if decision.status in ("action", "done") else errors.EXIT_NO_ACTION
        Path(args.emit_next_state).write_text(text, encoding="utf-8")
    if args.format == "json":
        out = decision.to_dict()
        out["fields"] = next_state(state, decision)["prev"]
        print(json.dumps(out, indent=2, sort_keys=True, ensure_ascii=False))
    elif args.format == "html":
        from .report import decision_html

        sys.stdout.write(decision_html(checked, decision, state, kb_path=args.kb, state_path=args.state))
    else:
        print(decision.render())
        print(_fields_text(decision, args.emit_next_state))
    return 0 if decision.status in ("action", "done") else errors.EXIT_NO_ACTION


FIELDS_SHOWN = 20


def _fields_text(decision, emitted: str | None) -> str:
    from .engine import fact_to_asp

    lines = ["", "next state (fields the next step reads as `prev`):"]
    fields = [fact_to_asp(_frozen(f)) for f in decision.fields]
    lines += [f"  {f}" for f in fields[:FIELDS_SHOWN]] or ["  (none)"]
    if len(fields) > FIELDS_SHOWN:
        lines.append(f"  ... and {len(fields) - FIELDS_SHOWN} more (--emit-next-state FILE writes them all)")
    if emitted:
        lines.append(f"written to {emitted}")
    return "\n".join(lines)


def _frozen(v):
    return tuple(_frozen(x) for x in v) if isinstance(v, (list, tuple)) else v


def _solve_explain(args, engine, state) -> int:
    from .drilldown import explain_atom

    results = [explain_atom(engine, state, a, depth=args.depth) for a in args.explain]
    if args.format == "json":
        print(json.dumps([r.to_dict() for r in results], indent=2, sort_keys=True, ensure_ascii=False))
    else:
        print("\n\n".join(r.render() for r in results))
    return 0


def _solve_compare(args, engine, state) -> int:
    from .drilldown import compare
    from .engine import Engine

    other = Engine(_load(args.compare))
    other.validate(state)
    result = compare(engine, other, state)
    if args.format == "json":
        print(json.dumps(result.to_dict(), indent=2, sort_keys=True, ensure_ascii=False))
    else:
        print(result.render(args.kb, args.compare))
    return 0


def register(add) -> None:
    sp = add("check", "type-check a KB and report every error with file:line:col", cmd_check)
    sp.add_argument("kb", help="root .kb file (includes are followed)")
    sp.add_argument("--ledger", help="also verify that every @prov(\"ledger:<id>\") stamp names an accepted proposal of this SQLite ledger")
    sp.add_argument("--format", choices=("text", "json", "gnu"), default="text", help="gnu: one `file:line:col: severity: message [code]` line per diagnostic on stdout")

    sp = add("fmt", "print KB files in the canonical format", cmd_fmt)
    sp.add_argument("files", nargs="+", help=".kb files")
    g = sp.add_mutually_exclusive_group()
    g.add_argument("--check", action="store_true", help="exit 1 if a file is not canonically formatted")
    g.add_argument("--write", action="store_true", help="rewrite files in place (atomically)")

    sp = add("compile", "print the compiled answer-set program, annotated with entry keys and DSL spans", cmd_compile)
    sp.add_argument("kb")
    sp.add_argument("--plain", action="store_true", help="omit the source-map comments")

    sp = add("solve", "decide one state: the chosen action, its rule and the proof tree", cmd_solve)
    sp.add_argument("kb")
    sp.add_argument("--state", required=True, help='state file, or - for stdin: JSON {"facts": [[pred, args...]], "prev": [...]} or ASP facts (docs/STATE.md)')
    sp.add_argument("--why-not", action="store_true", help="also explain the higher-priority rules that did not fire (every blocking literal, with values)")
    sp.add_argument("--explain", action="append", metavar="ATOM", help="why ATOM holds (its proof) or does not (each clause and the literal that blocks it); repeatable, e.g. --explain 'best_prior(N)'")
    sp.add_argument("--depth", type=int, default=3, help="how many levels --explain follows a missing atom down (default: %(default)s)")
    sp.add_argument("--compare", metavar="KB2", help="decide the same state under KB2 too: both actions and rules and the first differing proof node")
    sp.add_argument("--emit-next-state", metavar="FILE", help="write the next step's state (these facts, and this step's fields as prev) as JSON; - for stdout")
    sp.add_argument("--format", choices=("text", "json", "html"), default="text", help="html: a self-contained page with the collapsible proof tree and the KB sources")
