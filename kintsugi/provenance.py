"""L6 provenance: which ledger proposal last added or changed each KB entry.

The gate stamps every entry that an accepted edit adds or modifies with
``@prov("ledger:<proposal id>", "<op>")``. The stamp is written into the candidate
KB inside the same ledger transaction that records the proposal, so the id in the
file always names a committed, accepted proposal. A later stamp replaces an earlier
``ledger:`` stamp on the same entry (the full history stays in the ledger, see
:func:`blame`); other annotations, including hand-written ``@prov`` notes, are kept.

``kintsugi check KB --ledger L`` verifies that every ``ledger:`` id in a KB exists in
``L`` as an accepted proposal; ``kintsugi ledger blame KEY --ledger L`` prints the
history of one entry.
"""

from __future__ import annotations

import dataclasses
import json
import re

from . import ir
from .errors import Diagnostic, KBTypeError

PREFIX = "ledger:"
_ID = re.compile(r"ledger:(\d+)\Z")


def _bare(entry) -> object:
    """The entry without its annotations (what an edit changes)."""
    return dataclasses.replace(entry, annotations=()) if getattr(entry, "annotations", ()) else entry


def changed_keys(base: ir.KB, cand: ir.KB) -> list[str]:
    """Keys of ``cand`` entries that are new or differ from ``base`` (annotations ignored), in KB order."""
    old = {e.key: _bare(e) for e in base.entries}
    return [e.key for e in cand.entries if e.key not in old or old[e.key] != _bare(e)]


def ledger_ids(entry) -> list[tuple[ir.Annotation, int]]:
    """The ``@prov("ledger:<id>", ...)`` stamps of one entry."""
    out = []
    for a in getattr(entry, "annotations", ()):
        if a.name == "prov" and a.args and isinstance(a.args[0], str):
            m = _ID.match(a.args[0])
            if m:
                out.append((a, int(m.group(1))))
    return out


def stamp(kb: ir.KB, keys: list[str] | set[str], proposal_id: int, op: str) -> ir.KB:
    """``kb`` with each entry of ``keys`` stamped ``@prov("ledger:<id>", op)`` (earlier ledger stamps replaced)."""
    keys = set(keys)
    note = ir.Annotation("prov", (f"{PREFIX}{proposal_id}", op))
    entries = []
    for e in kb.entries:
        if e.key in keys and hasattr(e, "annotations"):
            kept = tuple(a for a in e.annotations if not (a.name == "prov" and a.args and isinstance(a.args[0], str) and a.args[0].startswith(PREFIX)))
            e = dataclasses.replace(e, annotations=kept + (note,))
        entries.append(e)
    return kb.replace_entries(tuple(entries))


def check_against_ledger(kb: ir.KB, ledger) -> list[Diagnostic]:
    """One diagnostic per ``ledger:`` stamp whose proposal is missing or was not accepted."""
    decisions = {p["id"]: p["decision"] for p in ledger.proposals()}
    problems = []
    for e in kb.entries:
        for ann, pid in ledger_ids(e):
            if pid not in decisions:
                msg = f"@prov names ledger proposal {pid}, which {ledger.path} does not have"
            elif decisions[pid] != "kept":
                msg = f"@prov names ledger proposal {pid}, which was not accepted ({decisions[pid]})"
            else:
                continue
            problems.append(Diagnostic("provenance", msg, ann.span, key=e.key))
    return problems


def raise_if_unknown(kb: ir.KB, ledger) -> None:
    problems = check_against_ledger(kb, ledger)
    if problems:
        raise KBTypeError(problems)


def blame(ledger, key: str) -> list[dict]:
    """Every proposal that targeted ``key`` or changed it, oldest first.

    A kept proposal counts when the entry differs between its base and candidate
    versions (so a ``rename`` or a bundled predicate shows up under its own key);
    a rejected one when its diff named the key.
    """
    from .syntax import kb_from_text

    out = []
    for p in ledger.proposals():
        touched = p["diff"].get("key") == key
        change = ""
        if p["decision"] == "kept" and p["cand_sha"]:
            try:
                before = kb_from_text(ledger.version(p["base_sha"])["text"], "<base>").get(key)
                after = kb_from_text(ledger.version(p["cand_sha"])["text"], "<cand>").get(key)
            except Exception:  # an unparsable stored version: fall back to the diff's key
                before = after = None
            if before is None and after is not None:
                change = "added"
            elif before is not None and after is None:
                change = "removed"
            elif before is not None and _bare(before) != _bare(after):
                change = "modified"
            touched = touched or bool(change)
        if touched:
            out.append(
                {
                    "id": p["id"],
                    "run_id": p["run_id"],
                    "created": p["created"],
                    "decision": p["decision"],
                    "reason": p["reason"],
                    "op": p["diff"].get("op"),
                    "change": change or ("targeted" if p["decision"] != "kept" else "unchanged"),
                    "rationale": p["diff"].get("rationale", ""),
                }
            )
    return out


def render_blame(key: str, rows: list[dict]) -> str:
    if not rows:
        return f"{key}: no proposal in the ledger touched this entry"
    lines = [f"{key}: {len(rows)} proposal(s)"]
    for r in rows:
        why = f" ({r['reason']})" if r["reason"] else ""
        rationale = f": {r['rationale']}" if r["rationale"] else ""
        lines.append(f"  #{r['id']:<4} {r['decision']}{why:<22} {r['op'] or '?':<18} {r['change']:<9}{rationale}")
    return "\n".join(lines)


def as_json(rows: list[dict]) -> str:
    return json.dumps(rows, indent=2, sort_keys=True)
