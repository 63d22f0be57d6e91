"""``kintsugi trace RUN_DIR [EPISODE]``: read a run's episode traces in the terminal.

Without EPISODE, the episodes that have a trace (the failed ones, or all of them after
``run --save-traces all``), one line each. With EPISODE (its id, its number in that list
or a unique part of its id), the episode step by step: what the policy saw (the state
facts that changed since the previous step, and the environment's feedback), the action
and the rule that chose it; ``--step N`` adds that step's proof tree, ``--proof`` every
step's. The last step's why-not (why the higher-priority rules did not fire) closes the
listing of a failed episode. Everything fits the terminal width (``--width``, default 80).
"""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

from .errors import DomainError, StateError

TRACE_FILES = ("traces.jsonl", "failed_traces.jsonl")


def load_traces(run_dir: str | Path) -> tuple[Path, list[dict]]:
    d = Path(run_dir)
    if d.is_file() and d.suffix == ".jsonl":
        path = d
    else:
        if not d.is_dir():
            raise DomainError(f"{run_dir}: no such run folder (give the folder `kintsugi run` wrote, e.g. runs/kitchen-dev-...)")
        path = next((d / n for n in TRACE_FILES if (d / n).is_file()), None)  # type: ignore[assignment]
        if path is None:
            raise DomainError(f"{run_dir}: no {' or '.join(TRACE_FILES)} in this folder (is it a `kintsugi run` output folder?)")
    out = []
    with open(path, encoding="utf-8") as f:
        for n, line in enumerate(f, 1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError as e:
                raise StateError(f"{path}:{n}: not a JSON line ({e.msg})") from None
            if not isinstance(rec, dict) or "episode_id" not in rec:
                raise StateError(f"{path}:{n}: not an episode trace (no episode_id)")
            rec.setdefault("success", False if path.name == "failed_traces.jsonl" else rec.get("success"))
            out.append(rec)
    return path, out


def pick(records: list[dict], which: str) -> dict:
    for r in records:
        if r["episode_id"] == which:
            return r
    if which.isdigit() and 1 <= int(which) <= len(records):
        return records[int(which) - 1]
    hits = [r for r in records if which in r["episode_id"]]
    if len(hits) == 1:
        return hits[0]
    if hits:
        names = ", ".join(r["episode_id"] for r in hits[:5])
        raise DomainError(f"episode {which!r} is ambiguous: {names}{', ...' if len(hits) > 5 else ''}")
    raise DomainError(f"no traced episode {which!r} (`kintsugi trace RUN_DIR` lists them; {len(records)} traced)")


def _cut(text: str, width: int) -> str:
    return text if len(text) <= width else text[: max(1, width - 1)] + "…"


def _wrap(text: str, width: int, first: str, rest: str, max_lines: int | None = None) -> list[str]:
    lines: list[str] = []
    for para in str(text).splitlines() or [""]:
        lines += textwrap.wrap(para, width=width, initial_indent=first if not lines else rest, subsequent_indent=rest, break_long_words=True, break_on_hyphens=False) or [first if not lines else rest]
    if max_lines is not None and len(lines) > max_lines:
        lines = lines[:max_lines]
        lines[-1] = _cut(lines[-1], width - 2) + " …"
    return lines


def _fact_text(f: list) -> str:
    from .engine import fact_to_asp

    def freeze(v):
        return tuple(freeze(x) for x in v) if isinstance(v, list) else v

    try:
        return fact_to_asp(freeze(f))
    except Exception:  # a trace written by another version: show it as it is
        return json.dumps(f)


def list_episodes(path: Path, records: list[dict], width: int) -> str:
    lines = [f"{path}: {len(records)} traced episode(s)", ""]
    idw = max([len(r["episode_id"]) for r in records] + [7])
    idw = min(idw, max(12, width - 40))
    lines.append(_cut(f"{'#':>3}  {'episode':<{idw}}  {'result':<7} {'steps':>5}  end", width))
    for i, r in enumerate(records, 1):
        steps = r.get("steps") or []
        last = steps[-1] if steps else {}
        end = r.get("error") or ({"none": "no action", "done": "done"}.get(last.get("status"), last.get("status")) if last.get("status") != "action" else last.get("rule") or "") or ""
        result = "solved" if r.get("success") else ("error" if r.get("error") else "failed")
        line = f"{i:>3}  {_cut(r['episode_id'], idw):<{idw}}  {result:<7} {len(steps):>5}  {end}"
        lines.append(_cut(line, width))
    lines.append("")
    lines += _wrap("show one: kintsugi trace RUN_DIR EPISODE (its id, its number or a unique part of its id)", width, "", "  ")
    return "\n".join(lines)


def _same(a: dict, b: dict) -> bool:
    return a.get("status") == b.get("status") == "action" and (a.get("action"), a.get("rule")) == (b.get("action"), b.get("rule")) and not a.get("feedback") and not b.get("feedback") and not a.get("error")


def show_episode(rec: dict, width: int, *, step: int | None = None, proofs: bool = False, facts: int = 6, collapse: bool = True) -> str:
    steps = rec.get("steps") or []
    result = "solved" if rec.get("success") else "FAILED"
    head = f"episode {rec['episode_id']}"
    if rec.get("family"):
        head += f"  (family {rec['family']})"
    out = _wrap(f"{head}: {result}, {len(steps)} step(s)", width, "", "  ")
    if rec.get("error"):
        out += _wrap(f"error: {rec['error']}", width, "", "       ")
    out.append("=" * min(width, 80))
    before: set[str] = set()
    i = 0
    while i < len(steps):
        s = steps[i]
        if step is not None and s.get("step", i) != step and not (step < 0 and i == len(steps) + step):
            before = _facts_of(s)
            i += 1
            continue
        run = 1
        if collapse and step is None and not proofs:  # a run of the same action by the same rule, without feedback
            while i + run < len(steps) and _same(steps[i + run], s):
                run += 1
        out += _step_lines(s, i, before, width, facts)
        if run > 1:
            last = steps[i + run - 1]
            calls = last.get("calls") or []
            out.append(_cut(f"     … repeated to step {last.get('step', i + run - 1)} ({run} steps in all)", width))
            if calls and calls != (s.get("calls") or []):
                out += _wrap("last do: " + "; ".join(str(c) for c in calls), width, "     ", "         ", 2)
        before = _facts_of(steps[i + run - 1])
        if proofs or step is not None:
            out += _proof_lines(s, width)
        i += run
    if steps and step is None and steps[-1].get("why_not"):
        out.append("")
        out += _why_not_lines(steps[-1], width)
    return "\n".join(out)


def _facts_of(s: dict) -> set[str]:
    st = s.get("state") or {}
    return {_fact_text(f) for f in st.get("facts", [])}


def _step_lines(s: dict, i: int, before: set[str], width: int, facts: int) -> list[str]:
    n = s.get("step", i)
    if s.get("status") == "action" or s.get("action"):
        what = f"{s.get('action')}"
        rule = s.get("rule") or ""
        short = rule.split(".", 2)[-1] if rule else ""
        line = f"{n:>3}  {what}"
        tail = f"  {short}" if short else ""
        if len(line) + len(tail) > width:
            out = [_cut(line, width), _cut(f"     by {rule}", width)]
        else:
            out = [line + " " * (width - len(line) - len(tail)) + tail]
    else:
        out = [_cut(f"{n:>3}  [{s.get('status', '?')}]  no action" if s.get("status") == "none" else f"{n:>3}  [{s.get('status', '?')}]", width)]
    if s.get("error"):
        out += _wrap(f"error: {s['error']}", width, "     ! ", "       ")
    now = _facts_of(s)
    if now:
        shown = sorted(now - before)  # what this observation added (facts repeated from the last step are left out)
        if shown and facts:
            label = "saw "
            for x in shown[:facts]:
                out.append(_cut(f"     {label}{x}", width))
                label = "    "
            if len(shown) > facts:
                out.append(f"         … and {len(shown) - facts} more new fact(s) (--facts N)")
    calls = s.get("calls") or []
    if calls and [str(c) for c in calls] != [s.get("action")]:
        out += _wrap("do: " + "; ".join(str(c) for c in calls), width, "     ", "         ", 2)
    fb = s.get("feedback")
    if fb:
        out += _wrap(str(fb).strip(), width, "     > ", "       ", 3)
    if s.get("invalid"):
        out.append("     (the environment rejected this action)")
    return out


def _proof_lines(s: dict, width: int) -> list[str]:
    from .proof import ProofNode

    t = s.get("trace")
    if not t:
        return ["     (no proof recorded for this step)"]
    node = _node(t, ProofNode)
    return ["     proof:"] + [ln for raw in node.render().split("\n") for ln in _wrap_tree(raw, width, "       ")]


def _wrap_tree(line: str, width: int, indent: str) -> list[str]:
    """Wrap one tree line under its own branch so the tree stays readable at any width."""
    full = indent + line
    if len(full) <= width:
        return [full]
    body = line.lstrip("│├└─ ")
    prefix = line[: len(line) - len(body)]
    cont = indent + prefix.replace("├──", "│  ").replace("└──", "   ").replace("─", " ") + "  "
    return textwrap.wrap(body, width=width, initial_indent=indent + prefix, subsequent_indent=cont, break_long_words=True, break_on_hyphens=False) or [full]


def _node(d: dict, cls):
    return cls(d.get("atom", "?"), d.get("key", "?"), d.get("kind", "?"), tuple(_node(c, cls) for c in d.get("children", [])), d.get("where", ""))


def _why_not_lines(s: dict, width: int) -> list[str]:
    out = [f"why not, at step {s.get('step', '?')} (higher-priority rules that did not fire):"]
    groups: list[tuple[list[dict], list[dict]]] = []
    for w in s.get("why_not") or []:
        fails = w.get("failures") or [{"where": "", "literal": w.get("blocked_by", ""), "text": w.get("reason", ""), "key": w.get("blocked_by_key", "")}]
        sig = (w.get("key"), w.get("priority"), [(f.get("where"), f.get("text")) for f in fails])
        if groups and groups[-1][0][-1].get("_sig") == sig:  # steps of one task blocked for the same reason
            groups[-1][0].append({**w, "_sig": sig})
            continue
        groups.append(([{**w, "_sig": sig}], fails))
    for ws, fails in groups:
        w = ws[0]
        names = ", ".join(x.get("name") for x in ws)
        out += _wrap(f"{names} (priority {w.get('priority')})  [{w.get('key')}]", width, "  ", "    ")
        if len(ws) > 1:
            fails = [{**f, "literal": f"each step of task {w.get('key', '').rsplit('.', 1)[-1]}"} if f.get("where") == "task step" else f for f in fails]
        for f in fails:
            where = f"{f.get('where')}: " if f.get("where") else ""
            out += _wrap(f"{where}{f.get('literal')}: {f.get('text')}  [{f.get('key')}]", width, "    ", "      ")
    return out


def cmd_trace(args) -> int:
    path, records = load_traces(args.run_dir)
    if not records:
        print(f"{path}: no traced episodes (every episode succeeded; `run --save-traces all` keeps them all)")
        return 0
    width = max(40, args.width)
    if args.episode is None:
        if args.format == "json":
            print(json.dumps([{"episode_id": r["episode_id"], "family": r.get("family"), "success": r.get("success"), "steps": len(r.get("steps") or [])} for r in records], indent=2))
        else:
            print(list_episodes(path, records, width))
        return 0
    rec = pick(records, args.episode)
    if args.format == "json":
        print(json.dumps(rec, indent=2, sort_keys=True, ensure_ascii=False))
        return 0
    print(show_episode(rec, width, step=args.step, proofs=args.proof, facts=args.facts, collapse=not args.all_steps))
    return 0


def register(add) -> None:
    sp = add("trace", "read a run's episode traces: each step's observation, action, rule, and the proof on demand", cmd_trace)
    sp.add_argument("run_dir", metavar="RUN_DIR", help="a folder written by `kintsugi run` (or its failed_traces.jsonl / traces.jsonl)")
    sp.add_argument("episode", metavar="EPISODE", nargs="?", help="episode id, its number in the listing, or a unique part of its id")
    sp.add_argument("--step", type=int, help="show only this step, with its proof tree (negative counts from the end)")
    sp.add_argument("--proof", action="store_true", help="show the proof tree of every step")
    sp.add_argument("--all-steps", action="store_true", help="do not fold a run of steps that repeat one action by one rule")
    sp.add_argument("--facts", type=int, default=6, metavar="N", help="state-fact changes shown per step (default: %(default)s; 0 hides them)")
    sp.add_argument("--width", type=int, default=80, help="line width (default: %(default)s)")
    sp.add_argument("--format", choices=("text", "json"), default="text")
