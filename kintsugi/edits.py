"""Typed edits (KBDiff) and the deterministic applier: the only way a KB changes.

A :class:`KBDiff` names an operation from a closed vocabulary, the layer and entry key
it touches, a payload (a DSL fragment parsed by the KB grammar, or a few structured
fields), and why (rationale, expected effect, evidence, the banks it is judged on).

``apply(kb, diff) -> (kb', audit)`` is pure: it never touches disk, and the same KB and
diff always give the same new KB (canonical text) and audit. Every failure is a
:class:`~kintsugi.errors.DiffError` whose message names the problem in words an
editor (human or LLM) can act on.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from . import ir
from .checker import check
from .errors import DiffError, KBError
from .syntax import format_kb, parse_fragment, parse_part

LayerName = Literal["S0", "L0", "L1", "L2", "L3", "L4", "L5", "L7"]

#: operation -> (layers it is admitted on, what it does)
OPERATIONS: dict[str, tuple[tuple[str, ...], str]] = {
    "add_predicate": (("L0", "L1"), "add a field/ground/target (L0) or pred (L1) entry; payload: its DSL text"),
    "modify_predicate": (("L0", "L1"), "replace the clauses of an existing L0/L1 relation; payload: the whole entry's DSL text (same key)"),
    "modify_threshold": (("L1",), "set a threshold's value within its declared bounds; payload: {\"value\": int}"),
    "add_rule": (("L4",), "add one policy rule; payload: `rule Name priority N when ... do ...`"),
    "remove_rule": (("L4", "L5"), "remove a rule or recovery rule by key; payload: empty"),
    "modify_rule_guard": (("L4", "L5"), "replace a rule's guard (a monitor's trigger); payload: the literals, e.g. `at(R), not open(R)`"),
    "modify_priority": (("L4", "L5"), "set the priority of a rule, recovery rule or monitor; payload: {\"priority\": int}"),
    "add_skill": (("L3",), "add a skill binding; payload: `skill NAME(P: type) = prim(...).`"),
    "extend_skill_body": (("L3",), "append primitive calls to a skill; payload: `command(\"...\")`"),
    "add_object_fact": (("L2",), "add ground facts to a relation, or declare an object; payload: `rel(a, b).` or `object x : t.`"),
    "update_affordance": (("L2",), "add/remove ground facts of an affordance; payload: {\"add\": \"f(a).\", \"remove\": \"f(b).\"}"),
    "add_operator_schema": (("L3",), "add an operator; payload: `operator name(P: t) pre ... eff ... skill S(P).`"),
    "add_precondition": (("L3",), "append literals to an operator's `pre`; payload: literals"),
    "remove_precondition": (("L3",), "remove literals from an operator's `pre`; payload: literals, exactly as written"),
    "add_effect": (("L3",), "append literals to an operator's `eff`; payload: literals"),
    "add_policy_schema": (("L4",), "add a group of policy rules, with the L0/L1 predicates and thresholds they introduce; payload: DSL text"),
    "add_monitor": (("L5",), "add a monitor, with the L0/L1 predicates and thresholds it introduces; payload: `monitor name when ... recover ... .`"),
    "add_recovery_rule": (("L5",), "add a recovery rule, with the predicates it introduces; payload: `recovery Name for monitor priority N when ... do ... .`"),
    "add_task_schema": (("L7",), "add one task schema, with the rules its steps name and the predicates they introduce; payload: `task name(P: t) when ... step ... done ... .`"),
    "update_decomposition": (("L7",), "replace a task's steps; payload: `step s : Rule until ... step t : do act(P)`"),
    "add_terminal_condition": (("L7",), "set a task's `done` condition; payload: literals"),
    "update_source_metadata": (("S0",), "change the doc string of an S0 entry (never a signature); payload: {\"doc\": str}"),
}
OpName = Literal[tuple(OPERATIONS)]  # type: ignore[valid-type]

ADD_KINDS = {
    "add_predicate": ("field", "ground", "target", "pred"),
    "add_rule": ("rule",),
    "add_skill": ("skill",),
    "add_operator_schema": ("operator",),
    "add_policy_schema": ("rule", "field", "ground", "pred", "threshold"),
    "add_monitor": ("monitor", "field", "ground", "pred", "threshold"),
    "add_recovery_rule": ("recovery", "field", "ground", "pred", "threshold"),
    "add_task_schema": ("task", "rule", "field", "ground", "pred", "threshold"),
}
#: a schema bundles entries; it must hold this kind (once for a task schema, at least once for a policy)
SCHEMA_ANCHOR = {"add_policy_schema": "rule", "add_task_schema": "task", "add_monitor": "monitor", "add_recovery_rule": "recovery"}
SINGLE_ANCHOR = {"task", "monitor", "recovery"}


class KBDiff(BaseModel):
    """One typed edit. JSON in, JSON out; ``KBDiff.model_json_schema()`` is what an LLM is shown."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    op: OpName = Field(description="operation from the closed vocabulary")  # type: ignore[valid-type]
    layer: LayerName = Field(description="layer the edited entry belongs to")
    key: str = Field(description="entry key, e.g. L4.rule.GrabTarget (for add_* ops: the key of the new entry)")
    path: str = Field(default="", description="part of the entry edited, e.g. guard, priority, pre, eff, value, steps, done")
    payload: Union[str, dict[str, Any]] = Field(default="", description="DSL fragment, or structured fields for value changes")
    rationale: str = Field(default="", description="why this edit: the diagnosis it follows from")
    expected_effect: str = Field(default="", description="what should change in the focused bank")
    evidence: list[str] = Field(default_factory=list, description="trajectory / episode ids the diagnosis is based on")
    focus_metric: str = Field(default="success", description="metric judged on the focused bank")
    focus_bank: str = Field(default="", description="bank the edit must improve")
    protect_bank: str = Field(default="", description="bank that must not regress")
    health_metric: str | None = Field(default=None, description="optional tie-break metric (higher is better)")

    @field_validator("key")
    @classmethod
    def _key(cls, v: str) -> str:
        parts = v.split(".")
        if len(parts) != 3 or parts[0] not in ir.LAYERS or parts[1] not in ir.LAYER_OF_KIND or not parts[2]:
            raise ValueError(f"{v!r} is not an entry key LAYER.kind.name (e.g. L4.rule.GrabTarget)")
        if ir.LAYER_OF_KIND[parts[1]] != parts[0]:
            raise ValueError(f"{v!r}: a {parts[1]} entry lives in layer {ir.LAYER_OF_KIND[parts[1]]}, not {parts[0]}")
        return v

    def digest(self) -> str:
        return hashlib.sha256(self.model_dump_json().encode()).hexdigest()[:16]


def diff_schema() -> dict:
    schema = KBDiff.model_json_schema()
    schema["description"] = "A typed KB edit. Operations and the layers they are admitted on:\n" + "\n".join(
        f"- {op} ({', '.join(layers)}): {doc}" for op, (layers, doc) in OPERATIONS.items()
    )
    return schema


def parse_diff(data: str | bytes | dict) -> KBDiff:
    """A KBDiff from JSON text or a dict; malformed input is a DiffError naming the problem."""
    try:
        if isinstance(data, (str, bytes)):
            try:
                raw = json.loads(data)
            except json.JSONDecodeError as e:
                raise DiffError(f"the diff is not valid JSON: {e.msg} at line {e.lineno} column {e.colno}", reason="apply_failed") from None
        else:
            raw = data
        if not isinstance(raw, dict):
            raise DiffError("a diff is a JSON object with at least op, layer and key", reason="apply_failed")
        return KBDiff.model_validate(raw)
    except ValidationError as e:
        problems = "; ".join(f"{'.'.join(str(x) for x in err['loc']) or 'diff'}: {err['msg']}" for err in e.errors())
        raise DiffError(f"malformed diff: {problems}", reason="apply_failed") from None


class Audit(BaseModel):
    model_config = ConfigDict(frozen=True)

    op: str
    layer: str
    key: str
    path: str
    rationale: str
    expected_effect: str
    before: str
    after: str
    base_sha: str
    new_sha: str


def kb_sha(kb: ir.KB) -> str:
    return hashlib.sha256(format_kb(kb).encode()).hexdigest()


# ------------------------------------------------------------------ the applier


def _fail(msg: str, diff: KBDiff) -> DiffError:
    return DiffError(f"{diff.op} {diff.key}: {msg}", reason="apply_failed")


def _text(diff: KBDiff) -> str:
    if not isinstance(diff.payload, str) or not diff.payload.strip():
        raise _fail("the payload must be DSL text", diff)
    return diff.payload


def _field(diff: KBDiff, name: str, typ) -> Any:
    if not isinstance(diff.payload, dict) or name not in diff.payload:
        raise _fail(f'the payload must be an object with field "{name}"', diff)
    v = diff.payload[name]
    if typ is int and (not isinstance(v, int) or isinstance(v, bool)):
        raise _fail(f'"{name}" must be an integer, got {v!r}', diff)
    if typ is str and not isinstance(v, str):
        raise _fail(f'"{name}" must be a string, got {v!r}', diff)
    return v


def _syntax(fn, diff: KBDiff, *args):
    try:
        return fn(*args)
    except KBError as e:
        raise DiffError(
            f"{diff.op} {diff.key}: the payload does not parse:\n{e.render()}", reason="apply_failed", diagnostics=e.diagnostics
        ) from None


#: id(base KB) -> (that KB, its unbounded-recursion warnings): a KB edited many times is checked once
_BASE_WARNINGS: dict[int, tuple[ir.KB, set]] = {}


def _refuse_unbounded(base: ir.KB, warnings, diff: KBDiff) -> None:
    """An edit may not introduce recursion that the grounder cannot finish (the checker's
    ``unbounded-recursion`` warning is an applier error for edits; warnings the KB already
    had stay warnings)."""
    new = [w for w in warnings if w.code == "unbounded-recursion"]
    if not new:
        return
    hit = _BASE_WARNINGS.get(id(base))
    if hit is not None and hit[0] is base:
        old = hit[1]
    else:
        try:
            old = {(w.key, w.message) for w in check(base).warnings if w.code == "unbounded-recursion"}
        except KBError:
            old = set()
        if len(_BASE_WARNINGS) > 16:
            _BASE_WARNINGS.clear()
        _BASE_WARNINGS[id(base)] = (base, old)
    added = [replace(w, severity="error") for w in new if (w.key, w.message) not in old]
    if added:
        body = "\n".join(w.render() for w in added)
        raise DiffError(
            f"{diff.op} {diff.key}: the edit makes the grounder unbounded (it would never finish a decision):\n{body}\n"
            "bound the recursion in the direction it grows, or build no new terms in a recursive head",
            reason="apply_failed",
            diagnostics=added,
        )


def apply(kb: ir.KB, diff: KBDiff) -> tuple[ir.KB, Audit]:
    """Apply one diff; raise DiffError if it is not admitted or the result does not type-check."""
    layers, _doc = OPERATIONS[diff.op]
    if diff.layer not in layers:
        raise _fail(f"operation {diff.op} is not admitted on layer {diff.layer} (only on {', '.join(layers)})", diff)
    key_layer = diff.key.split(".")[0]
    if key_layer != diff.layer:
        raise _fail(f"the key is in layer {key_layer} but the diff says layer {diff.layer}", diff)
    entries = list(kb.entries)
    index = {e.key: i for i, e in enumerate(entries)}
    before = ""
    if diff.op in ADD_KINDS:
        new = _syntax(parse_fragment, diff, _text(diff), f"<{diff.op}>")
        if not new:
            raise _fail("the payload holds no entry", diff)
        anchor = SCHEMA_ANCHOR.get(diff.op)
        if anchor is None and len(new) != 1:
            raise _fail(f"the payload must hold exactly one entry, it holds {len(new)}", diff)
        if anchor is not None:
            anchors = [e for e in new if e.kind == anchor]
            if not anchors or (anchor in SINGLE_ANCHOR and len(anchors) != 1):
                raise _fail(f"{diff.op} needs {'exactly one' if anchor in SINGLE_ANCHOR else 'at least one'} {anchor} entry", diff)
            if not any(e.key == diff.key for e in anchors):
                raise _fail(f"the payload's {anchor} entries do not include {diff.key}", diff)
        for e in new:
            if e.kind not in ADD_KINDS[diff.op]:
                raise _fail(f"{diff.op} adds {'/'.join(ADD_KINDS[diff.op])} entries, the payload holds a {e.kind}", diff)
            if e.key in index:
                raise _fail(f"{e.key} already exists; edit it instead of adding it again", diff)
        if anchor is None and new[0].key != diff.key:
            raise _fail(f"the payload defines {new[0].key}, not {diff.key}", diff)
        entries.extend(new)
        after = "\n".join(e.dsl() for e in new)
    else:
        if diff.op == "add_object_fact" and diff.key.split(".")[1] == "object":
            obj = _syntax(parse_fragment, diff, _text(diff), "<add_object_fact>")
            if len(obj) != 1 or not isinstance(obj[0], ir.ObjectDef) or obj[0].key != diff.key:
                raise _fail(f"the payload must be one `object` declaration defining {diff.key}", diff)
            if diff.key in index:
                raise _fail(f"{diff.key} already exists", diff)
            entries.append(obj[0])
            after = obj[0].dsl()
        else:
            if diff.key not in index:
                close = [k for k in index if k.split(".")[1] == diff.key.split(".")[1]]
                hint = f" (entries of that kind: {', '.join(close[:8])})" if close else ""
                raise _fail(f"no entry {diff.key} in the KB{hint}", diff)
            i = index[diff.key]
            old = entries[i]
            before = old.dsl()
            if diff.op == "remove_rule":
                del entries[i]
                after = ""
            elif diff.op == "modify_predicate":
                new = _syntax(parse_fragment, diff, _text(diff), "<modify_predicate>")
                if len(new) != 1 or new[0].key != diff.key:
                    raise _fail(f"the payload must be one entry defining {diff.key}", diff)
                entries[i] = replace(new[0], annotations=getattr(old, "annotations", ()))
                after = entries[i].dsl()
            else:
                entries[i] = _modify(old, diff)
                after = entries[i].dsl()
    new_kb = kb.replace_entries(tuple(entries))
    try:
        checked = check(new_kb)
    except KBError as e:
        raise DiffError(
            f"{diff.op} {diff.key}: the edited KB does not type-check:\n{e.render()}", reason="apply_failed", diagnostics=e.diagnostics
        ) from None
    _refuse_unbounded(kb, checked.warnings, diff)
    audit = Audit(
        op=diff.op,
        layer=diff.layer,
        key=diff.key,
        path=diff.path,
        rationale=diff.rationale,
        expected_effect=diff.expected_effect,
        before=before,
        after=after,
        base_sha=kb_sha(kb),
        new_sha=kb_sha(new_kb),
    )
    return new_kb, audit


def _modify(old, diff: KBDiff):
    op = diff.op
    if op == "modify_threshold":
        if not isinstance(old, ir.Threshold):
            raise _fail("modify_threshold edits a threshold entry", diff)
        v = _field(diff, "value", int)
        if not old.lo <= v <= old.hi:
            raise _fail(f"value {v} is outside the threshold's bounds [{old.lo}, {old.hi}]", diff)
        return replace(old, value=v)
    if op == "modify_priority":
        if not isinstance(old, (ir.Rule, ir.Recovery, ir.Monitor)):
            raise _fail("modify_priority edits a rule, recovery rule or monitor", diff)
        return replace(old, priority=_field(diff, "priority", int))
    if op == "modify_rule_guard":
        if not isinstance(old, (ir.Rule, ir.Recovery, ir.Monitor)):
            raise _fail("modify_rule_guard edits a rule or recovery rule guard, or a monitor's trigger", diff)
        lits = _syntax(parse_part, diff, _text(diff), "body", "<guard>")
        return replace(old, trigger=lits) if isinstance(old, ir.Monitor) else replace(old, guard=lits)
    if op == "extend_skill_body":
        if not isinstance(old, ir.Skill):
            raise _fail("extend_skill_body edits a skill", diff)
        return replace(old, calls=old.calls + _syntax(parse_part, diff, _text(diff), "calls", "<calls>"))
    if op in ("add_precondition", "remove_precondition", "add_effect"):
        if not isinstance(old, ir.Operator):
            raise _fail(f"{op} edits an operator", diff)
        lits = _syntax(parse_part, diff, _text(diff), "body", "<literals>")
        if op == "add_precondition":
            return replace(old, pre=old.pre + lits)
        if op == "add_effect":
            return replace(old, eff=old.eff + lits)
        missing = [l.dsl() for l in lits if l not in old.pre]
        if missing:
            raise _fail(f"not preconditions of {old.name}: {', '.join(missing)} (it has: {ir.body_dsl(old.pre) or 'none'})", diff)
        return replace(old, pre=tuple(l for l in old.pre if l not in lits))
    if op == "add_object_fact":
        if not isinstance(old, ir.Relation) or old.kind not in ("relation", "affordance"):
            raise _fail("add_object_fact adds facts to an L2 relation (or declares an object)", diff)
        facts = _facts(diff, _text(diff), old)
        return replace(old, clauses=old.clauses + tuple(f for f in facts if f not in old.clauses))
    if op == "update_affordance":
        if not isinstance(old, ir.Relation) or old.kind != "affordance":
            raise _fail("update_affordance edits an L2 affordance", diff)
        if not isinstance(diff.payload, dict) or not set(diff.payload) <= {"add", "remove"} or not diff.payload:
            raise _fail('the payload must be {"add": "f(a).", "remove": "f(b)."} (either or both)', diff)
        add = _facts(diff, diff.payload.get("add", ""), old) if diff.payload.get("add") else ()
        remove = _facts(diff, diff.payload.get("remove", ""), old) if diff.payload.get("remove") else ()
        absent = [c.dsl() for c in remove if c not in old.clauses]
        if absent:
            raise _fail(f"cannot remove facts that are not there: {' '.join(absent)}", diff)
        kept = tuple(c for c in old.clauses if c not in remove)
        return replace(old, clauses=kept + tuple(c for c in add if c not in kept))
    if op == "update_decomposition":
        if not isinstance(old, ir.Task):
            raise _fail("update_decomposition edits a task schema", diff)
        return replace(old, steps=_syntax(parse_part, diff, _text(diff), "steps", "<steps>"))
    if op == "add_terminal_condition":
        if not isinstance(old, ir.Task):
            raise _fail("add_terminal_condition edits a task schema", diff)
        return replace(old, done=_syntax(parse_part, diff, _text(diff), "body", "<done>"))
    if op == "update_source_metadata":
        if not isinstance(old, (ir.Source, ir.Raw, ir.Primitive)):
            raise _fail("update_source_metadata edits an S0 source, raw or primitive entry", diff)
        if not isinstance(diff.payload, dict) or set(diff.payload) != {"doc"}:
            raise _fail('the payload must be exactly {"doc": "..."}: S0 signatures are read-only', diff)
        return replace(old, doc=_field(diff, "doc", str))
    raise _fail(f"operation {op} cannot edit {old.key}", diff)  # pragma: no cover


def _facts(diff: KBDiff, text: str, rel: ir.Relation) -> tuple[ir.Clause, ...]:
    wrapped = f"{rel.kind} {rel.name} {{ {text} }}"
    entries = _syntax(parse_fragment, diff, wrapped, "<facts>")
    clauses = entries[0].clauses if entries else ()
    if not clauses:
        raise _fail("the payload holds no facts", diff)
    return clauses


# ------------------------------------------------------------------ disk


def write_kb_atomic(path: str | Path, kb: ir.KB) -> None:
    """Write the canonical text of ``kb`` so that ``path`` is always either old or new."""
    path = Path(path)
    text = format_kb(kb)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=str(path.parent or "."))
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
