"""Repair benchmark: inject seeded faults into a working KB (or its world) and let the search
editor repair them through the gate.

    python benchmarks/repair/run.py --domain kitchen --faults 30 --json -

For each fault: the unmutated KB's focus/protect/held-out levels are measured once, and
its focus rollouts are recorded (every state it decided on). A KB mutation that takes the
same decision on every recorded state reproduces those rollouts exactly (the environments
are deterministic per seed), so it is excluded without a rollout ("same decisions"); any
other fault (and every drift) is rolled out on the focus bank, and one that does not change
focus success is excluded too ("same success"). The rest are handed to ``evolve`` with the
search editor, which sees only the faulty KB in its sandbox (never the unmutated KB, the
fault, or the ledger). The gate runs in process (:class:`LocalVerifier`): a candidate's
rollout stops once it can no longer pass, and an accepted candidate is always measured in
full. A fault is *repaired* when the final KB's focus is back to the unmutated level,
protect did not regress below the unmutated level, and the held-out bank (never shown to
the editor) is no worse than the unmutated KB's.

By default the focus and protect banks take turns as the focus (``--rotate``, see
``kintsugi.harness.loop.evolve``): once the focus bank has no failure left, or the editor has
nothing for its failures, the protect bank's failures are the evidence and the edit must
improve it without regressing the focus bank. Both are train/dev banks; the held-out bank is
never in the loop. ``--no-rotate`` keeps the roles fixed.

``--faults N`` is the number of effective KB-mutation faults wanted (effective drifts when
only ``drift`` is asked for): faults are drawn (seeded, round-robin over the classes) until
N were effective or the pool ran out.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))
os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
os.environ.setdefault("MUJOCO_GL", "egl")

from faults import MUTATIONS, Fault, mutations  # noqa: E402

import drift as drift_mod  # noqa: E402
from kintsugi.domain import BankOptions, EpisodeSpec  # noqa: E402
from kintsugi.gate import load_kb  # noqa: E402
from kintsugi.harness.loop import evolve  # noqa: E402
from kintsugi.harness.search import SearchEditor, ontology  # noqa: E402
from kintsugi.harness.search.rollout import LocalVerifier  # noqa: E402
from kintsugi.syntax import format_kb  # noqa: E402
from kintsugi.syntax import kb_from_text  # noqa: E402
from kintsugi.verifier import Bank, Verifier  # noqa: E402


@dataclass(frozen=True)
class FixedBank(Bank):
    """A bank of explicit episodes (e.g. one MetaWorld seed per MT10 task)."""

    fixed: tuple = ()
    fixed_split: str = "train"

    def specs(self) -> list[EpisodeSpec]:
        return list(self.fixed)

    def split(self) -> str:
        return self.fixed_split

    def heldout(self) -> bool:
        return self.fixed_split == "heldout"


def _mw_bank(domain: str, split: str, index: int, tasks: int | None) -> FixedBank:
    from kintsugi.registry import get_domain

    specs = get_domain("metaworld").specs("mt10", BankOptions(split=split, episodes=index + 1))
    per = {}
    for s in specs:
        per.setdefault(s.family, []).append(s)
    chosen = [v[index] for k, v in sorted(per.items())][: tasks or None]
    fixed = tuple(EpisodeSpec(domain, f"mt10-{split}-{index}", s.episode_id, s.horizon, s.family, s.seed, s.params) for s in chosen)
    return FixedBank(domain, f"mt10-{split}-{index}", fixed=fixed, fixed_split=split)


def _alf_bank(domain: str, bank: str, per_family: int, offset: int, split: str) -> FixedBank:
    from kintsugi.registry import get_domain

    specs = get_domain("alfworld").specs(bank)
    per: dict[str, list] = {}
    for s in specs:
        per.setdefault(s.family, []).append(s)
    chosen = [s for fam in sorted(per) for s in per[fam][offset : offset + per_family]]
    fixed = tuple(EpisodeSpec(domain, f"{Path(bank).stem}-{offset}-{per_family}", s.episode_id, s.horizon, s.family, s.seed, s.params) for s in chosen)
    return FixedBank(domain, f"{Path(bank).stem}-{offset}-{per_family}", fixed=fixed, fixed_split=split)


#: domain -> (KB, bank factory(domain name) -> (focus, protect, heldout))
def banks_for(domain: str, args) -> tuple[Bank, Bank, Bank]:
    if domain.startswith("kitchen"):
        return Bank(domain, "seed:0-29"), Bank(domain, "seed:30-59"), Bank(domain, "heldout")
    if domain.startswith("textcraft"):
        return Bank(domain, "seed:0-19"), Bank(domain, "seed:20-29"), Bank(domain, "seed:1000-1019")
    if domain.startswith("metaworld"):
        return _mw_bank(domain, "train", 0, args.tasks), _mw_bank(domain, "train", 1, args.tasks), _mw_bank(domain, "heldout", 0, args.tasks)
    if domain.startswith("alfworld"):
        dev = str(ROOT / "kb/alfworld/banks/dev_seen.txt")
        train = str(ROOT / "kb/alfworld/banks/dev_train.txt")
        return _alf_bank(domain, "@" + dev, 1, 0, "dev"), _alf_bank(domain, "@" + train, 1, 0, "train"), _alf_bank(domain, "@" + dev, 1, 3, "dev")
    raise SystemExit(f"no banks for domain {domain}")


KBS = {
    "kitchen": "kb/examples/kitchen.kb",
    "textcraft": "kb/textcraft/textcraft.kb",
    "metaworld": "kb/metaworld/metaworld.kb",
    "alfworld": "kb/alfworld/alfworld.kb",
}


def rebank(b: Bank, domain: str) -> Bank:
    if isinstance(b, FixedBank):
        fixed = tuple(EpisodeSpec(domain, s.bank, s.episode_id, s.horizon, s.family, s.seed, s.params) for s in b.fixed)
        return FixedBank(domain, b.name, fixed=fixed, fixed_split=b.fixed_split)
    return Bank(domain, b.name, b.limit, b.options)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--domain", required=True, choices=sorted(KBS))
    ap.add_argument("--faults", type=int, default=30, help="effective faults wanted (default 30)")
    ap.add_argument("--classes", default=",".join(MUTATIONS + ("drift",)), help="comma-separated fault classes")
    ap.add_argument("--seed", type=int, default=0, help="fault seed")
    ap.add_argument("--editor-seed", type=int, default=0)
    ap.add_argument("--max-sites", type=int, default=8, help="failure points the editor re-decides per candidate (default 8)")
    ap.add_argument("--kind-screen", type=int, default=10, help="candidates of each kind the editor pre-screens per round (default 10)")
    ap.add_argument("--max-screen", type=int, default=200, help="candidates the editor pre-screens per round at most (default 200)")
    ap.add_argument("--quota", type=int, default=1, help="passing candidates of each kind the editor compares per round (default 1)")
    ap.add_argument("--unsafe-rank", type=int, help="ranks a candidate that changes a decision of a successful focus episode is demoted by (default: the editor's)")
    ap.add_argument("--rotate", action=argparse.BooleanOptionalAction, default=True, help="focus and protect banks take turns as the focus: they swap when the focus bank has no failure left or the editor has nothing for its failures (default: on; --no-rotate: off)")
    ap.add_argument("--rotate-after", type=int, default=0, metavar="N", help="with --rotate: also swap after N rejections in a row (default 0: never)")
    ap.add_argument("--key-penalty", type=int, default=2, metavar="R", help="ranks a rejected edit demotes the other edits of the same entry (thresholds excepted; default 2 here, the editor's own default is 0)")
    ap.add_argument("--threshold-demotion", choices=("kind", "key"), default="key", help="a rejected threshold move demotes only the threshold moved (key, default here) or every threshold (kind, the editor's own default)")
    ap.add_argument("--per-rule", type=int, default=1, choices=(0, 1, 2), help="guard edits and priority moves: quota per rule (1, default here; the editor's own default is 0), per kind (0), or per rule for guard edits only (2)")
    ap.add_argument("--max-wall", type=float, help="stop drawing new faults after this many seconds")
    ap.add_argument("--rounds", type=int, default=40, help="proposals per fault (default 40)")
    ap.add_argument("--max-accepted", type=int, default=10)
    ap.add_argument("--budget-episodes", type=int, default=600, help="evaluation episodes per fault (default 600)")
    ap.add_argument("--max-injected", type=int, default=400, help="stop drawing faults after this many (default 400)")
    ap.add_argument("--no-early-stop", action="store_true", help="measure every candidate completely (the gate's decisions are the same)")
    ap.add_argument("--tasks", type=int, help="metaworld: only the first N MT10 tasks per bank")
    ap.add_argument("--only", help="comma-separated fault ids (e.g. drop_literal-021,drift-005): run only these (the others are drawn but skipped, not counted)")
    ap.add_argument("--ontology-rank", type=int, help=f"rank of the editor's L2 ontology candidates (default {ontology.RANK}; lower is screened and proposed earlier)")
    ap.add_argument("--json", help="write the result JSON here (- for stdout)")
    ap.add_argument("--keep", help="keep run directories under this folder")
    args = ap.parse_args(argv)
    if args.ontology_rank is not None:
        ontology.RANK = args.ontology_rank
    classes = tuple(c for c in args.classes.split(",") if c)
    t_all = time.perf_counter()
    kb_path = ROOT / KBS[args.domain]
    base_kb = load_kb(kb_path)
    focus, protect, heldout = banks_for(args.domain, args)
    ref = LocalVerifier(args.domain, focus, protect, smoke=0, allow_heldout=True)  # measures the held-out bank; the editor's loop never sees it
    traj = record_focus(base_kb, args.domain, focus)
    ref._store(ref._key(format_kb(base_kb), focus), [r for r, _ in traj], focus)
    f0 = ref._evaluate(base_kb, focus)[0]
    p0 = ref._evaluate(base_kb, protect)[0]
    h0 = ref._evaluate(base_kb, heldout)[0]
    screen = DecisionScreen(base_kb, traj)
    log(f"unmutated {args.domain}: focus {focus.name} {f0.solved}/{f0.total} ({screen.n_states} decisions recorded), protect {protect.name} {p0.solved}/{p0.total}, "
        f"held-out {heldout.name} {h0.solved}/{h0.total} ({time.perf_counter() - t_all:.1f} s)")
    rows: list[dict] = []
    counts: dict[str, dict[str, int]] = {}
    stream = _faults(args, base_kb, classes)
    stopped_early = False
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="repair-"))
    work.mkdir(parents=True, exist_ok=True)
    want_mut = any(c in MUTATIONS for c in classes)
    only = set(filter(None, (args.only or "").split(",")))
    for fault in stream:
        if only and fault.fault_id not in only:
            continue
        effective = sum(1 for r in rows if (r["class"] in MUTATIONS) == want_mut)
        if effective >= args.faults or sum(c["injected"] for c in counts.values()) >= args.max_injected:
            break
        if args.max_wall and time.perf_counter() - t_all > args.max_wall:
            log(f"wall-time cap ({args.max_wall} s) reached after {len(rows)} faults")
            stopped_early = True
            break
        cnt = counts.setdefault(fault.cls, {"injected": 0, "excluded_same_decisions": 0, "excluded_same_success": 0})
        cnt["injected"] += 1
        dom = drift_mod.register(args.domain, fault.drift) if fault.drift else args.domain
        fb = rebank(focus, dom)
        kb = base_kb if fault.drift else kb_from_text(fault.kb_text, f"{fault.fault_id}.kb")
        if not fault.drift:
            same, where = screen.same_decisions(kb)
            if same:
                cnt["excluded_same_decisions"] += 1
                log(f"{fault.fault_id} {fault.description}: the same decision on all {screen.n_states} recorded focus states, excluded without a rollout")
                continue
        if fault.drift and drift_mod.untouched(args.domain, fault.drift, [st for _i, st in screen.states], [b[1] for b in screen.base]):
            cnt["excluded_same_decisions"] += 1
            log(f"{fault.fault_id} {fault.description}: touches none of the {screen.n_states} recorded focus states and decisions, excluded without a rollout")
            continue
        v = LocalVerifier(dom, fb, rebank(protect, dom), smoke=0, early_stop=not args.no_early_stop)  # the gate of this fault's repair
        fm = v._evaluate(kb, fb)[0]
        if fm.solved == f0.solved:
            cnt["excluded_same_success"] += 1
            log(f"{fault.fault_id} {fault.description}: focus unchanged ({fm.solved}/{fm.total}), excluded")
            continue
        rows.append(repair_one(args, fault, dom, kb, f0, p0, h0, fm, focus, protect, heldout, work, v))
    table = aggregate(rows, counts, classes)
    out = {
        "domain": args.domain, "kb": KBS[args.domain], "fault_seed": args.seed, "editor_seed": args.editor_seed,
        "banks": {"focus": focus.name, "protect": protect.name, "heldout": heldout.name},
        "unmutated": {"focus": [f0.solved, f0.total], "protect": [p0.solved, p0.total], "heldout": [h0.solved, h0.total], "recorded_focus_decisions": screen.n_states},
        "budget": {"ontology_rank": ontology.RANK, "rounds": args.rounds, "max_accepted": args.max_accepted, "episodes_per_fault": args.budget_episodes, "max_sites": args.max_sites, "kind_screen": args.kind_screen, "quota": args.quota, "max_screen": args.max_screen, "unsafe_rank": args.unsafe_rank, "per_rule": args.per_rule, "rotate": args.rotate, "rotate_after": args.rotate_after, "key_penalty": args.key_penalty, "threshold_demotion": args.threshold_demotion, "early_stop": not args.no_early_stop},
        "stopped_early_by_wall_cap": stopped_early,
        "table": table, "faults": rows, "wall_s": round(time.perf_counter() - t_all, 1),
    }
    print_table(table, sys.stderr)
    if args.json:
        text = json.dumps(out, indent=2, sort_keys=True) + "\n"
        if args.json == "-":
            sys.stdout.write(text)
        else:
            Path(args.json).write_text(text, encoding="utf-8")
    return 0


def record_focus(kb, domain: str, bank: Bank) -> list[tuple]:
    """The unmutated KB's focus rollouts: (record, the states it decided on, in order)."""
    from kintsugi.checker import check
    from kintsugi.engine import Engine, State
    from kintsugi.registry import get_domain
    from kintsugi.runner import run_episode

    engine, dom = Engine(check(kb)), get_domain(domain)
    out = []
    for spec in bank.specs():
        rec = run_episode(engine, dom, spec, save_traces="all")
        states = [State.of(s["state"]["facts"], s["state"]["prev"]) for s in rec.steps_log if "state" in s]
        if len(states) != len(rec.steps_log):
            raise SystemExit(f"episode {spec.episode_id}: a step of the unmutated KB's rollout has no state ({rec.error})")
        rec.steps_log = [s for s in rec.steps_log if not rec.success]  # a failed episode's log feeds failure points
        out.append((rec, states))
    return out


class DecisionScreen:
    """Sound fault exclusion without a rollout. The environments are deterministic per
    episode seed, and an episode's next state depends only on the previous state and the
    decision taken there (the ground primitive calls sent, and the L0 fields carried into
    the next state). A mutated KB that takes the unmutated KB's decision on every state of
    the unmutated KB's recorded focus rollouts therefore reproduces those rollouts exactly,
    success included, and is excluded without being rolled out. (Not covered: a mutated KB
    so much slower that it hits an episode's wall budget; none of these faults adds work.)"""

    def __init__(self, kb, traj: list[tuple]):
        from kintsugi.checker import check
        from kintsugi.engine import Engine

        self.states = [(i, st) for _rec, sts in traj for i, st in enumerate(sts)]
        self.n_states = len(self.states)
        base = Engine(check(kb))
        self.base = [self._sig(base, i, st) for i, st in self.states]

    @staticmethod
    def _sig(engine, i, st):
        from kintsugi.harness.search.quick import outcome

        status, _action, calls, fields = outcome(engine, st)
        return (status, calls, fields)

    def same_decisions(self, kb) -> tuple[bool, int]:
        """(every decision the same?, index of the first state decided differently or -1)."""
        from kintsugi.checker import check
        from kintsugi.engine import Engine
        from kintsugi.errors import KintsugiError

        try:
            engine = Engine(check(kb))
        except KintsugiError:
            return False, 0
        for n, ((i, st), want) in enumerate(zip(self.states, self.base)):
            if self._sig(engine, i, st) != want:
                return False, n
        return True, -1


def _faults(args, base_kb, classes):
    muts = mutations(base_kb, args.seed, tuple(c for c in classes if c in MUTATIONS))
    drifts = list(drift_mod.DRIFTS.get(args.domain, ())) if "drift" in classes else []
    k = 0
    n_classes = max(1, len([c for c in classes if c in MUTATIONS]))
    for i, f in enumerate(muts):
        yield f
        if drifts and (i + 1) % n_classes == 0:
            d = drifts.pop(0)
            k += 1
            yield Fault(f"drift-{k:03d}", "drift", f"{args.domain} drift {d}", drift=d)
    for d in drifts:
        k += 1
        yield Fault(f"drift-{k:03d}", "drift", f"{args.domain} drift {d}", drift=d)


def repair_one(args, fault, dom, kb, f0, p0, h0, fm, focus, protect, heldout, work, gatev) -> dict:
    t0 = time.perf_counter()
    fdir = work / fault.fault_id
    fdir.mkdir(parents=True, exist_ok=True)
    start = fdir / "faulty.kb"
    start.write_text(format_kb(kb), encoding="utf-8")
    extra = {} if args.unsafe_rank is None else {"unsafe_rank": args.unsafe_rank}
    editor = SearchEditor(args.editor_seed, max_sites=args.max_sites, kind_screen=args.kind_screen, quota=args.quota, max_screen=args.max_screen, per_rule=args.per_rule, key_penalty=args.key_penalty, threshold_demotion=args.threshold_demotion, **extra)
    fb, pb, hb = rebank(focus, dom), rebank(protect, dom), rebank(heldout, dom)
    with open(fdir / "evolve.log", "w") as out:
        res = evolve(
            dom, start, editor, focus=fb.name, protect=pb.name, run_dir=fdir / "run", rounds=args.rounds, smoke=0, workers=1,
            budget_episodes=args.budget_episodes, banks=(fb, pb), max_accepted=args.max_accepted, out=out, verifier=gatev,
            rotate=args.rotate, rotate_after=args.rotate_after,
        )
    final = load_kb(fdir / "run" / "kb" / "active.kb")
    ff = gatev._evaluate(final, fb)[0]  # complete measurements (an accepted KB was measured in full by the gate)
    pf = gatev._evaluate(final, pb)[0]
    v = LocalVerifier(dom, fb, pb, smoke=0, allow_heldout=True)  # measuring the held-out bank, after the loop
    hf = v._evaluate(final, hb)[0]
    hm = v._evaluate(kb, hb)[0]
    b = res.budget
    repaired = ff.solved >= f0.solved and pf.solved >= p0.solved and hf.solved >= h0.solved
    row = {
        "fault": fault.fault_id, "class": fault.cls, "description": fault.description,
        "focus": {"unmutated": f0.solved, "faulty": fm.solved, "final": ff.solved, "total": ff.total},
        "protect": {"unmutated": p0.solved, "final": pf.solved, "total": pf.total},
        "heldout": {"unmutated": h0.solved, "faulty": hm.solved, "final": hf.solved, "total": hf.total},
        "repaired": repaired, "accepted": b["accepted"], "candidates_tried": b["attempted"],
        "stopped_early": len(gatev.stopped_early),
        "screened": sum(r["screened"] for r in editor.stats), "skipped_no_change": sum(r["no_change"] for r in editor.stats),
        "episodes": b["eval_episodes"], "wall_s": round(time.perf_counter() - t0, 1),
        "accepted_edits": _accepted(fdir / "run"),
        "accepted_payloads": _accepted(fdir / "run", payloads=True),
    }
    log(f"{fault.fault_id} {fault.description}: focus {fm.solved}->{ff.solved}/{ff.total} (unmutated {f0.solved}), held-out {hf.solved}/{hf.total} (unmutated {h0.solved}); "
        f"{'REPAIRED' if repaired else 'not repaired'}; {b['accepted']} accepted / {b['attempted']} tried ({len(gatev.stopped_early)} stopped early), {b['eval_episodes']} episodes, {row['wall_s']} s")
    return row


def _accepted(run_dir: Path, payloads: bool = False) -> list[str]:
    from kintsugi.ledger import Ledger

    led = Ledger(run_dir / "ledger.sqlite")
    kept = [p["diff"] for p in led.proposals() if p["decision"] == "kept"]
    if payloads:
        return [f"{d.get('key')}: {json.dumps(d.get('payload'), sort_keys=True) if isinstance(d.get('payload'), dict) else d.get('payload')}" for d in kept]
    return [f"{d.get('op')} {d.get('key')}" for d in kept]


def aggregate(rows, counts, classes) -> list[dict]:
    out = []
    for c in classes + ("all_mutations",):
        group = MUTATIONS if c == "all_mutations" else (c,)
        rs = [r for r in rows if r["class"] in group]
        inj = sum(counts.get(x, {}).get("injected", 0) for x in group)
        ex_d = sum(counts.get(x, {}).get("excluded_same_decisions", 0) for x in group)
        ex_s = sum(counts.get(x, {}).get("excluded_same_success", 0) for x in group)
        if not inj:
            continue
        n = len(rs)
        mean = lambda k: round(sum(r[k] for r in rs) / n, 1) if n else None  # noqa: E731
        out.append({
            "class": c, "injected": inj, "excluded": ex_d + ex_s, "excluded_same_decisions": ex_d, "excluded_same_success": ex_s,
            "faults": n, "repaired": sum(r["repaired"] for r in rs),
            "repaired_pct": round(100 * sum(r["repaired"] for r in rs) / n, 1) if n else None,
            "accepted_edits": mean("accepted"), "candidates_tried": mean("candidates_tried"), "screened": mean("screened"),
            "episodes": mean("episodes"), "wall_s": mean("wall_s"),
        })
    return out


def print_table(table, f) -> None:
    hdr = f"{'class':<18} {'inj':>4} {'ex.dec':>6} {'ex.succ':>7} {'n':>3} {'repaired':>9} {'accepted':>9} {'tried':>6} {'screened':>9} {'episodes':>9} {'wall s':>7}"
    print(hdr, file=f)
    for r in table:
        rep = f"{r['repaired']}/{r['faults']}" if r["faults"] else "-"
        print(f"{r['class']:<18} {r['injected']:>4} {r['excluded_same_decisions']:>6} {r['excluded_same_success']:>7} {r['faults']:>3} {rep:>9} {r['accepted_edits'] or 0:>9} {r['candidates_tried'] or 0:>6} "
              f"{r['screened'] or 0:>9} {r['episodes'] or 0:>9} {r['wall_s'] or 0:>7}", file=f)


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


if __name__ == "__main__":
    sys.exit(main())
