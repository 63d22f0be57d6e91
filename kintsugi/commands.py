"""Subcommands that drive domains: ``run``, ``ablate``, ``domains`` and ``episodes``."""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

from .errors import DomainError, KBError, UsageError


def _specs(args):
    from .registry import get_domain

    from .domain import BankOptions

    domain = get_domain(args.domain)
    try:
        options = BankOptions(
            split=getattr(args, "split", None), episodes=getattr(args, "episodes", None), limit=getattr(args, "limit", None),
            s0=getattr(args, "s0", None),
        )
    except ValueError as e:
        raise DomainError(f"bad bank options: {e}") from None
    specs = domain.specs(args.bank, options)
    if not specs:
        raise DomainError(f"bank {args.bank!r} of domain {args.domain!r} has no episodes")
    # a domain with several S0 contracts picks its default KB from the contract
    kb = args.kb or (domain.default_kb(s0=options.s0) if options.s0 else domain.default_kb())
    if kb is None:
        raise DomainError(f"domain {args.domain!r} has no default KB; pass --kb PATH")
    return domain, specs, kb


def _slug(bank: str) -> str:
    """A short folder-name form of a bank (game paths and lists become a digest)."""
    import hashlib
    import re

    if re.fullmatch(r"[A-Za-z0-9_:.-]{1,40}", bank):
        return bank.replace(":", "_")
    return "bank-" + hashlib.sha256(bank.encode()).hexdigest()[:10]


def _print_summary(title: str, s: dict) -> None:
    rate = f"{100 * s['success_rate']:.1f}%"
    print(f"{title}: solved {s['solved']}/{s['total']} ({rate}), mean steps {s['mean_steps']}, wall {s.get('wall_s', 0):.1f}s", file=sys.stderr)
    if len(s.get("per_family", {})) > 1:
        for fam, v in s["per_family"].items():
            print(f"  {fam:<40} {v['solved']:>4}/{v['total']:<4} mean steps {v['mean_steps']}", file=sys.stderr)


_RATIO_LABELS = {
    "phase_wall": "wall of the two phases",
    "episode_wall": "wall per episode",
    "episode_cpu": "CPU per episode",
}


def _ratios(summary: dict, records: list, n_new: int, stats, bsum: dict, brecs: list[dict]) -> dict:
    """KB policy / baseline, three ways. The two phases run one after the other, so their
    wall times see whatever else the machine did meanwhile, and include each side's start-up
    (worker pools, imports); per episode, each episode's own clock (its environment built
    inside it on both sides); CPU per episode, the seconds the episodes' processes spent,
    the one figure a loaded machine does not move."""
    out = {}
    if summary.get("wall_s") and bsum.get("wall_s"):
        out["phase_wall"] = round(summary["wall_s"] / bsum["wall_s"], 3)
    kb_wall = sum(r.wall_s for r in records) / len(records) if records else 0.0
    b_wall = sum(float(r.get("wall_s") or 0.0) for r in brecs) / len(brecs) if brecs else 0.0
    if kb_wall and b_wall:
        out["episode_wall"] = round(kb_wall / b_wall, 3)
    b_cpu = [float(r["cpu_s"]) for r in brecs if r.get("cpu_s") is not None]
    if n_new and stats.cpu_s and b_cpu and sum(b_cpu):
        out["episode_cpu"] = round((stats.cpu_s / n_new) / (sum(b_cpu) / len(b_cpu)), 3)
    return out


def cmd_run(args) -> int:
    from .backends import BackendConfig, RunStats
    from .runlog import RESUMED, RunLog, load_done, read_manifest
    from .runner import kb_digest, run_bank, run_baseline, summarize, write_records

    manifest = None
    if args.resume:
        manifest = read_manifest(args.resume)
        for k in RESUMED:
            if k in manifest:
                setattr(args, k, manifest[k])
    elif not args.domain or not args.bank:
        raise UsageError("run needs --domain and --bank, or --resume RUN_DIR")
    domain, specs, kb = _specs(args)
    kb_sha = kb_digest(kb)
    done: dict = {}
    if manifest is not None:
        out_dir = Path(args.resume)
        if kb_sha != manifest["kb_sha"]:
            raise DomainError(f"{kb} changed since the run in {out_dir} started (KB digest {manifest['kb_sha']} -> {kb_sha}); start a new run")
        ids = {s.episode_id for s in specs}
        done = {k: r for k, r in load_done(out_dir).items() if k in ids}
        print(f"resuming {out_dir}: {len(done)}/{len(specs)} episodes already recorded", file=sys.stderr)
    else:
        out_dir = Path(args.out or Path("runs") / f"{args.domain}-{_slug(args.bank)}-{time.strftime('%Y%m%d-%H%M%S')}")
        manifest = {k: getattr(args, k, None) for k in RESUMED}
        manifest.update(kb=str(kb), kb_sha=kb_sha)
    log = RunLog(out_dir, manifest, fresh=not args.resume, done=[r for s in specs if (r := done.get(s.episode_id)) is not None])
    cfg = BackendConfig.from_args(args)
    stats = RunStats(cfg.name, cfg.workers)
    t0 = time.perf_counter()
    try:
        todo = [s for s in specs if s.episode_id not in done]
        new = run_bank(
            args.domain, todo, kb, progress=not args.no_progress, label=f"{args.domain}:{args.bank}", save_states=args.save_states,
            save_traces=args.save_traces, backend=cfg, on_record=log.append, stats=stats,
        )
    finally:
        log.close(finished=False)
    by_id = {**done, **{r.episode_id: r for r in new}}
    records = [by_id[s.episode_id] for s in specs]
    summary = summarize(records, wall_s=time.perf_counter() - t0)
    summary.update(domain=args.domain, bank=args.bank, kb=str(kb), kb_sha=kb_sha, zero_llm_calls=True, llm_calls=0, workers=args.workers, backend=stats.as_dict())
    if done:
        summary["resumed_episodes"] = len(done)
    _print_summary(f"KB policy {kb}", summary)
    baselines, brecords = {}, {}
    names = list(domain.baselines()) if args.baseline == "all" else ([] if args.baseline in (None, "none") else [args.baseline])
    for name in names:
        if name not in domain.baselines():
            raise DomainError(f"domain {args.domain} has no baseline {name!r} (has: {', '.join(domain.baselines()) or 'none'})")
        t1 = time.perf_counter()
        bstats = RunStats("local", cfg.workers)
        # the same local pool as the KB policy's (scheduling, recycling, clocks); on Ray too
        brecs = run_baseline(args.domain, name, specs, progress=not args.no_progress, backend=cfg, stats=bstats)
        bsum = summarize(brecs, wall_s=time.perf_counter() - t1)
        bsum["backend"] = bstats.as_dict()
        bsum["records"] = f"baseline_{name}.jsonl"
        bsum["kb_over_baseline"] = ratios = _ratios(summary, records, len(new), stats, bsum, brecs)
        baselines[name], brecords[name] = bsum, brecs
        _print_summary(f"baseline {name}", bsum)
        if ratios:
            print("  KB/baseline: " + ", ".join(f"{_RATIO_LABELS[k]} {v:.2f}x" for k, v in ratios.items()), file=sys.stderr)
    if baselines:
        summary["baselines"] = baselines
    write_records(out_dir, records, summary)
    for name, brecs in brecords.items():  # each baseline episode as its policy reported it
        with open(Path(out_dir) / f"baseline_{name}.jsonl", "w", encoding="utf-8") as f:
            f.writelines(json.dumps(r, sort_keys=True, default=str) + "\n" for r in brecs)
    log.close(finished=True)
    print(f"records: {out_dir}/episodes.jsonl, failed traces: {out_dir}/failed_traces.jsonl", file=sys.stderr)
    if args.json == "-":
        print(json.dumps(summary, indent=2, sort_keys=True))
    elif args.json:
        Path(args.json).write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    return 0


def cmd_ablate(args) -> int:
    from .ablation import ablate
    from .backends import BackendConfig
    from .checker import check
    from .runner import run_bank, summarize
    from .syntax import format_kb, kb_from_modules, load_modules

    domain, specs, kb_path = _specs(args)
    kb = kb_from_modules(load_modules(kb_path))
    variants = [("full KB", None, ())]
    for layer in args.layer or []:
        variants.append((f"-{layer}", layer, ()))
    for comp in args.component or []:
        variants.append((f"-{comp}", None, (comp,)))
    if len(variants) == 1:
        variants += [(f"-{l}", l, ()) for l in ("L0", "L1", "L2", "L3", "L4", "L5", "L7") if any(e.layer == l for e in kb.entries)]
    rows = []
    collected = None
    if args.readouts:
        from .engine import Engine
        from .readouts import collect

        collected = collect(domain, specs, Engine(kb), stress_episodes=args.stress_episodes)
    with tempfile.TemporaryDirectory() as tmp:
        for label, layer, keys in variants:
            variant = kb if layer is None and not keys else ablate(kb, layer, keys)
            try:
                check(variant)
            except KBError as e:
                print(f"{label}: the ablated KB does not type-check, skipped:\n{e.render()}", file=sys.stderr)
                rows.append({"variant": label, "solved": None, "total": len(specs), "success_rate": None, "mean_steps": None})
                continue
            path = Path(tmp) / "variant.kb"
            path.write_text(format_kb(variant), encoding="utf-8")
            t0 = time.perf_counter()
            recs = run_bank(args.domain, specs, str(path), progress=not args.no_progress, label=label, backend=BackendConfig.from_args(args))
            s = summarize(recs, wall_s=time.perf_counter() - t0)
            rows.append({"variant": label, **{k: s[k] for k in ("solved", "total", "success_rate", "mean_steps")}})
            if collected is not None:
                from .engine import Engine
                from .readouts import readouts

                rows[-1]["effect_failures"] = sum(r.effect_failures for r in recs)
                rows[-1].update(readouts(Engine(variant), domain, collected).to_json())
    extra = ("query", "plan", "effect", "stress") if collected is not None else ()
    head = "".join(f" {k:>11}" for k in extra) + (f" {'eff.fail':>8}" if extra else "")
    print(f"{'variant':<36} {'solved':>8} {'rate':>7} {'mean steps':>10}{head}")
    for r in rows:
        if r["solved"] is None:
            print(f"{r['variant']:<36} {'n/a':>8} {'':>7} {'(does not type-check)':>10}")
            continue
        cols = "".join(f" {('n/a' if r.get(k) is None else str(r[k]['passed']) + '/' + str(r[k]['total'])):>11}" for k in extra)
        cols += f" {r.get('effect_failures', 0):>8}" if extra else ""
        print(f"{r['variant']:<36} {r['solved']:>4}/{r['total']:<4} {100 * r['success_rate']:>6.1f}% {str(r['mean_steps']):>10}{cols}")
    if args.json == "-":
        print(json.dumps(rows, indent=2))
    elif args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")
    return 0


def _common(sp, required: bool = True) -> None:
    from .backends import add_backend_args
    from .runner import default_workers

    sp.add_argument("--domain", required=required, help="domain name (see `kintsugi domains`)")
    sp.add_argument("--bank", required=required, help="bank of episodes, e.g. agenteval, valid_seen, seed:0-99")
    sp.add_argument("--kb", help="KB file (default: the domain's own KB)")
    sp.add_argument("--workers", type=int, default=default_workers(), help="worker processes (default: %(default)s)")
    sp.add_argument("--limit", type=int, help="run only the first N episodes of the bank")
    sp.add_argument("--split", help="seed split for domains that have one (train|heldout)")
    sp.add_argument("--episodes", type=int, help="episodes per task for domains that have tasks")
    sp.add_argument("--s0", help="S0 contract for domains that have several (alfworld: text|text+admissible); picks the default KB too")
    sp.add_argument("--json", help="write the JSON summary to a file, or - for stdout")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_backend_args(sp)


def cmd_domains(args) -> int:
    from .registry import domain_names, get_domain

    for name in domain_names():
        try:
            domain = get_domain(name)
            banks = domain.banks()
            print(f"{name}: " + "; ".join(f"{b} ({d})" for b, d in banks.items()))
            print("  splits: " + "; ".join(f"{s.name} [{s.kind}] {s.description}" for s in domain.splits().values()))
        except DomainError as e:
            print(f"{name}: unavailable: {e}")
    return 0


def _episode_specs(args):
    from .domain import BankOptions
    from .registry import get_domain

    domain = get_domain(args.domain)
    try:
        options = BankOptions(split=args.split, episodes=args.episodes, limit=args.limit)
    except ValueError as e:
        raise DomainError(f"bad bank options: {e}") from None
    return domain, domain.specs(args.bank, options)


def _jsonable(value):
    """``describe`` output made JSON-safe (tuples become lists, other objects their str)."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return str(value)


def cmd_episodes(args) -> int:
    """Print every episode of a bank as its domain describes it (``Domain.describe``)."""
    domain, specs = _episode_specs(args)
    entries = []
    for spec in specs:
        entry = {"episode_id": spec.episode_id}
        entry.update(_jsonable(domain.describe(spec)))
        entries.append(entry)
    if args.json is None:
        for e in entries:
            rest = " ".join(f"{k}={json.dumps(v, separators=(',', ':'))}" for k, v in e.items() if k != "episode_id")
            print(f"{e['episode_id']} {rest}")
        print(f"{len(entries)} episode(s) in {args.domain}:{args.bank}", file=sys.stderr)
        return 0
    out: dict = {"domain": args.domain, "bank": args.bank, "count": len(entries), "episodes": entries}
    seeds = {e.get("seed") for e in entries}
    if len(seeds) == 1:
        out.update(env=args.domain, seed=seeds.pop())
    if entries and all({"objects", "goal", "init_atoms"} <= set(e) for e in entries):
        # the fixtures' own layout, parallel to `episodes`: tasks[k] = {objects, goal}
        out["tasks"] = [{k: e[k] for k in ("objects", "simulator_state", "goal") if k in e} for e in entries]
        out["init_atoms"] = [e["init_atoms"] for e in entries]
    text = json.dumps(out, indent=1)
    if args.json == "-":
        print(text)
    else:
        Path(args.json).write_text(text + "\n", encoding="utf-8")
    return 0


def register(add) -> None:
    sp = add("run", "roll the KB policy out over a bank of episodes (no LLM calls)", cmd_run)
    _common(sp, required=False)
    sp.add_argument("--resume", metavar="RUN_DIR", help="finish an interrupted run: run only the episodes its episodes.jsonl lacks (same KB, bank and options)")
    sp.add_argument("--out", help="folder for per-episode records and failed traces (default: runs/...)")
    sp.add_argument("--save-states", metavar="DIR", help="write every step's state as JSON, with the decision taken (for `kintsugi solve`)")
    sp.add_argument("--save-traces", choices=("failed", "all"), default="failed", help="proof traces of every step of the failed episodes (default) or of all episodes (traces.jsonl); read them with `kintsugi trace`")
    sp.add_argument("--baseline", default="none", help="also run a peer baseline of the domain: a name, all, or none")
    sp = add("ablate", "run the KB with each layer (or named entries) removed and print the success table", cmd_ablate)
    _common(sp)
    sp.add_argument("--layer", action="append", help="layer to remove (repeatable): L0 L1 L2 L3 L4 L5 L7")
    sp.add_argument("--component", action="append", help="entry key or key prefix to empty, e.g. L2.relation.spatial_prior")
    sp.add_argument("--readouts", action="store_true", help="also the query, plan, effect and stress readouts of every variant (kintsugi.readouts)")
    sp.add_argument("--stress-episodes", type=int, default=3, help="episodes the stress probe replays with an invalid command injected (default 3)")
    add("domains", "list the registered domains and their banks", cmd_domains)
    sp = add("episodes", "print every episode of a bank as its domain describes it (specs, initial states, goals)", cmd_episodes)
    sp.add_argument("--domain", required=True, help="domain name (see `kintsugi domains`)")
    sp.add_argument("--bank", required=True, help="bank of episodes, e.g. test, seed:3, dev")
    sp.add_argument("--split", help="seed split for domains that have one (train|heldout)")
    sp.add_argument("--episodes", type=int, help="episodes per task (or per seed) for domains that have them")
    sp.add_argument("--limit", type=int, help="only the first N episodes of the bank")
    sp.add_argument("--json", nargs="?", const="-", help="print JSON (to stdout, or to the file given)")

