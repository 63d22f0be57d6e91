"""Subcommands for edits: apply, verify, gate, diff-schema, ledger.

The commands that run the editing loop (evolve, repair) and export live in the harness
(:mod:`kintsugi.harness.commands`); the command line composes both.
"""

from __future__ import annotations

import difflib
import json
import sys
import time
from pathlib import Path

from .backends import BackendConfig, add_backend_args
from .errors import DiffError, KintsugiError
from .runner import default_workers


def _read_diff(path: str):
    from .edits import parse_diff

    try:
        text = sys.stdin.read() if path == "-" else Path(path).read_text(encoding="utf-8")
    except OSError as e:
        raise DiffError(f"cannot read diff {path}: {e.strerror}") from None
    return parse_diff(text)


def cmd_apply(args) -> int:
    from .edits import apply, write_kb_atomic
    from .gate import load_kb
    from .syntax import format_kb

    kb = load_kb(args.kb)
    diff = _read_diff(args.diff)
    new, audit = apply(kb, diff)
    if args.output:
        write_kb_atomic(args.output, new)
        print(f"wrote {args.output} ({audit.new_sha[:12]})", file=sys.stderr)
    else:
        sys.stdout.write(format_kb(new))
    print(json.dumps(audit.model_dump(), indent=2), file=sys.stderr)
    return 0


def _bank_options(args):
    from .domain import BankOptions

    return BankOptions(split=getattr(args, "split", None), episodes=getattr(args, "episodes", None), s0=getattr(args, "s0", None))


def _verifier(args):
    from .verifier import Bank, Verifier

    opts = _bank_options(args)
    return Verifier(
        args.domain, Bank(args.domain, args.focus, args.limit, opts), Bank(args.domain, args.protect, args.limit, opts),
        health=args.health, smoke=args.smoke, workers=args.workers, allow_heldout=args.allow_heldout, backend=backend_config(args),
    )


def backend_config(args):
    """The backend and budgets the command's options name (:meth:`BackendConfig.from_args`)."""
    return BackendConfig.from_args(args)


def cmd_verify(args) -> int:
    from .gate import load_kb

    verdict = _verifier(args).verify(load_kb(args.kb), load_kb(args.candidate))
    if args.format == "json":
        print(json.dumps(verdict.as_dict(), indent=2, sort_keys=True))
    else:
        print(verdict.render())
    return 0 if verdict.accepted else 1


def cmd_gate(args) -> int:
    from .gate import gate
    from .ledger import Ledger, manifest

    ledger = Ledger(args.ledger)
    run_id = ledger.start_run(manifest(domain=args.domain, focus=args.focus, protect=args.protect, health=args.health, editor="cli"))
    result = gate(args.kb, _read_diff(args.diff), _verifier(args), ledger, name=args.name or Path(args.kb).stem, run_id=run_id)
    print(result.feedback())
    return 0 if result.decision == "kept" else (4 if result.decision == "apply_failed" else 1)


def cmd_schema(args) -> int:
    from .edits import diff_schema

    print(json.dumps(diff_schema(), indent=2))
    return 0


def _ago(t: float) -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(t))


def cmd_ledger(args) -> int:
    from .edits import write_kb_atomic
    from .ledger import Ledger
    from .syntax import kb_from_text

    ledger = Ledger(args.ledger)
    if args.action == "list":
        for p in ledger.proposals(args.run):
            d = p["diff"]
            op, key = (d.get("op", "(unparsed)"), d.get("key", "")) if "raw" not in d else ("(unparsed)", repr(d["raw"])[:40])
            print(f"{p['id']:>4}  {_ago(p['created'])}  {p['decision']:<18} {p['reason'] or '':<18} {op:<20} {key}")
        for e in ledger.events():
            print(f"   -  {_ago(e['created'])}  {e['kind']:<18} {e['name']:<18} {e['sha'][:12]}  {e['note'] or ''}")
    elif args.action == "show":
        print(json.dumps(ledger.proposal(int(args.target)), indent=2, sort_keys=True))
    elif args.action == "diff":
        p = ledger.proposal(int(args.target))
        a = ledger.version(p["base_sha"])["text"].splitlines(keepends=True)
        b = ledger.version(p["cand_sha"])["text"].splitlines(keepends=True) if p["cand_sha"] else a
        sys.stdout.writelines(difflib.unified_diff(a, b, f"{p['base_sha'][:12]}", f"{(p['cand_sha'] or p['base_sha'])[:12]}"))
    elif args.action == "blame":
        from .provenance import as_json, blame, render_blame

        if not args.target:
            raise KintsugiError("ledger blame needs an entry key, e.g. L4.rule.OpenGoalRecep")
        rows = blame(ledger, args.target)
        print(as_json(rows) if args.format == "json" else render_blame(args.target, rows))
    elif args.action == "budget":
        b = ledger.budget(args.run)
        if args.format == "json":
            print(json.dumps(b, indent=2))
        else:
            print(f"{'attempted':>10} {'apply failed':>13} {'verifier rejected':>18} {'accepted':>9} {'eval episodes':>14}")
            print(f"{b['attempted']:>10} {b['apply_failed']:>13} {b['verifier_rejected']:>18} {b['accepted']:>9} {b['eval_episodes']:>14}")
    elif args.action == "rollback":
        if not args.target or not args.kb:
            raise KintsugiError("ledger rollback needs a version sha (prefix) and --kb PATH to restore")
        name = args.name or Path(args.kb).stem
        sha = ledger.rollback(name, args.target, note=f"rollback via CLI to {args.target}")
        write_kb_atomic(args.kb, kb_from_text(ledger.version(sha)["text"], args.kb))
        print(f"{name}: deployed version is now {sha[:12]}; wrote {args.kb}")
    return 0


def add_verifier_args(sp) -> None:
    """The options of every command that runs the verifier gate: the banks, the backend, the budgets."""
    add_backend_args(sp)
    sp.add_argument("--domain", required=True)
    sp.add_argument("--focus", required=True, help="bank the candidate must improve")
    sp.add_argument("--protect", required=True, help="bank that must not regress")
    sp.add_argument("--health", help="declared tie-break metric: steps, solved_steps, invalid_actions, recovery_firings")
    sp.add_argument("--smoke", type=int, default=3, help="episodes of the execution smoke gate (default 3)")
    sp.add_argument("--limit", type=int, help="use only the first N episodes of each bank")
    sp.add_argument("--workers", type=int, default=default_workers())
    sp.add_argument("--split", help="seed split of both banks for domains that have one (e.g. train); see `kintsugi domains`")
    sp.add_argument("--episodes", type=int, help="episodes per task (or per seed) of both banks, for domains that have tasks")
    sp.add_argument("--s0", help="S0 contract of both banks for domains that have several (alfworld: text|text+admissible)")
    sp.add_argument("--allow-heldout", action="store_true", help="allow a held-out split as focus or protect bank (tuning on test data: a deliberate act)")


def register(add) -> None:
    """apply, verify, gate; :func:`register_audit` adds diff-schema and ledger (the command line puts the
    harness commands, :func:`kintsugi.harness.commands.register`, between the two)."""
    sp = add("apply", "apply one KBDiff (JSON) to a KB; print the new canonical KB or write it atomically", cmd_apply)
    sp.add_argument("kb")
    sp.add_argument("diff", help="diff JSON file, or - for stdin")
    sp.add_argument("-o", "--output", help="write the new KB here (atomically) instead of stdout")

    sp = add("verify", "run the verifier gate on a candidate KB against the current one", cmd_verify)
    sp.add_argument("--kb", required=True, help="the deployed KB")
    sp.add_argument("--candidate", required=True, help="the candidate KB")
    sp.add_argument("--format", choices=("text", "json"), default="text")
    add_verifier_args(sp)

    sp = add("gate", "apply + verify + record one diff; deploy the KB file only if accepted", cmd_gate)
    sp.add_argument("--kb", required=True)
    sp.add_argument("--diff", required=True)
    sp.add_argument("--ledger", required=True, help="SQLite ledger file")
    sp.add_argument("--name", help="KB name in the ledger (default: file stem)")
    add_verifier_args(sp)


def register_audit(add) -> None:
    """diff-schema, ledger."""
    add("diff-schema", "print the JSON Schema of a KBDiff (with the operation vocabulary)", cmd_schema)

    sp = add("ledger", "inspect the audit ledger: list, show ID, diff ID, blame KEY, budget, rollback SHA --kb PATH", cmd_ledger)
    sp.add_argument("action", choices=("list", "show", "diff", "blame", "budget", "rollback"))
    sp.add_argument("target", nargs="?", help="proposal id (show, diff), entry key (blame) or version sha prefix (rollback)")
    sp.add_argument("--ledger", required=True)
    sp.add_argument("--run", help="restrict to one run id")
    sp.add_argument("--kb", help="rollback: the KB file to restore")
    sp.add_argument("--name", help="KB name in the ledger (default: file stem of --kb)")
    sp.add_argument("--format", choices=("text", "json"), default="text")

