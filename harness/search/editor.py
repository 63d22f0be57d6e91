"""The search editor: one KBDiff per round from the verifier's failure evidence, no LLM.

Each round it reads exactly two files of the sandbox, the deployed KB (``kb/active.kb``)
and the failure points the loop wrote for it (``summaries/failure_points.jsonl``), and
logs both reads. It never reads an earlier KB version, the ledger or any file outside the
run directory. It re-decides the failure points with the current KB (``Engine.decide``
with why-not), generates candidates (:mod:`.candidates`), and pre-screens them in order:
a candidate is applied (pure, type-checked) and the failure states are decided again
with it; a candidate that changes the decision at no failure point (status, action, the
primitive calls with their arguments, the fields carried over) is skipped without a
rollout. Of the candidates that pass (at most ``quota`` of each kind, screening at most
``kind_screen`` of each kind; for threshold moves ``quota`` and two screened values per
threshold; with ``per_rule`` (on in the repair benchmark, off by default) for guard edits
and priority moves ``quota`` and ``kind_screen`` per rule, at most
``KIND_CAP`` x ``kind_screen`` of the kind; when none passes, 4x and then 16x as many, at most
``max_screen`` in all), the one of the lowest rank with the best score is proposed.

The score of a passing candidate: failed episodes whose decision it changes at the sites
(ties: more failed episodes changed at any failure point of the evidence), minus earlier decisions that made
progress (``progress`` points) whose action it changes, minus ``LOST_WEIGHT`` x the
successful focus episodes whose action it changes at a ``kept`` point (a state of a
successful episode of the same bank; the environments are deterministic per seed, so a
candidate that decides the same on every state of a successful episode provably still
solves it). A candidate that changes any kept decision is unsafe: a safe candidate wins over
an unsafe one of the same rank (``unsafe_rank`` > 0 demotes unsafe ones by that many ranks;
``safe_quota`` lets only safe candidates use their kind's quota: both measured worse on the
kitchen train banks, off by default). Ties: evidence order. The gate decides. Each rejection by the gate demotes that kind of edit
by two ranks, except a rejected threshold move, which is first followed by the smaller move the
same way (bisection, once per threshold, direction and KB); an accepted edit halves the
demotions, and an accepted threshold move is continued the same way first. Screen results are
cached per KB version, so a rejected proposal makes the next round cheap.

Deterministic for a given seed: the seed only permutes candidates of equal rank and kind.
"""

from __future__ import annotations

import hashlib
import json
import random
import time
from pathlib import Path

from kintsugi.checker import check
from kintsugi.edits import apply, kb_sha, parse_diff
from kintsugi.engine import Engine, State
from kintsugi.errors import KintsugiError
from kintsugi.syntax import kb_from_text

from ..editor_base import Editor, EditorError, Round
from ..evidence import FILE_NAME, FailurePoint, read_points
from .candidates import Candidate, Site, generate, round_robin
from .quick import outcome

MAX_SCREEN = 600
#: ranks a candidate that changes a decision of a successful focus episode (a ``kept`` point)
#: is demoted by (0: a safe candidate wins over an unsafe one of the same rank only; 1: also over
#: one of the rank below). 0 since delete_rule-016 (kitchen, train banks) took 13 proposals with 1, 11 with 0
UNSAFE_RANK = 0
#: weight of a successful episode whose action changes at a kept point ("may be lost") in the score
LOST_WEIGHT = 2
#: kinds whose quota and screening limit are per rule (with ``per_rule``); thresholds are per threshold
PER_RULE_KINDS = ("guard_add", "guard_drop", "priority")
#: with ``per_rule=2``: guard edits only (priority moves keep one quota for the kind)
PER_RULE_GUARD_KINDS = ("guard_add", "guard_drop")
#: with per-rule quotas, at most this many times ``kind_screen`` candidates of one kind are screened per pass
KIND_CAP = 3
#: ranks a kind of edit is demoted by for each rejection by the gate
PENALTY = 2


class SearchEditor(Editor):
    name = "search"

    def __init__(self, seed: int = 0, *, max_screen: int = MAX_SCREEN, max_sites: int = 16, quota: int = 2, kind_screen: int = 40, unsafe_rank: int = UNSAFE_RANK, per_rule: int = 0, safe_quota: int = 0, key_penalty: int = 0, threshold_demotion: str = "kind"):
        super().__init__()
        if max_screen < 1 or max_sites < 1:
            raise EditorError("search editor: max_screen and max_sites must be positive")
        self.seed = seed
        self.model = f"search:seed={seed}"
        self.max_screen = max_screen
        self.max_sites = max_sites
        #: every file the editor read: {"round", "path", "bytes"}
        self.access_log: list[dict] = []
        #: one row per round: candidates generated, screened, skipped (no change), apply failures
        self.stats: list[dict] = []
        self.proposals: list[dict] = []
        self.quota = quota
        self.kind_screen = kind_screen
        #: ranks an unsafe candidate (one that changes a decision of a successful episode) is demoted by
        self.unsafe_rank = unsafe_rank
        #: guard edits and priority moves: quota and screening limit per rule (1) or per kind (0).
        #: Off by default: with the defaults (quota 2, kind_screen 40) it lost the CLI repair of a
        #: kitchen DepositAtGoal/GoToTarget swap in 4 rounds (tests/test_repair_cli.py); the repair
        #: benchmark turns it on (--per-rule 1, measured: kitchen 13/22 against 11/22)
        self.per_rule = per_rule
        #: the quota counts safe candidates only (an unsafe one does not end its kind's screening)
        self.safe_quota = safe_quota
        self._tried: set[tuple[str, str]] = set()
        self._screen_cache: dict[tuple[str, str], tuple] = {}
        #: kinds of edit the gate rejected since the last acceptance (each rejection demotes the kind one rank)
        self._penalty: dict[str, int] = {}
        self._last_kind: str | None = None
        #: entries (rule, relation, monitor...) whose non-threshold edit the gate rejected since the
        #: last acceptance: each rejection demotes that entry's edits key_penalty ranks
        self.key_penalty = key_penalty
        self._key_penalty: dict[str, int] = {}
        self._last_key: str | None = None
        #: a rejected threshold move (after its bisection) demotes every threshold ("kind",
        #: the default) or only the threshold moved ("key")
        if threshold_demotion not in ("kind", "key"):
            raise EditorError(f"search editor: threshold_demotion must be 'kind' or 'key', not {threshold_demotion!r}")
        self.threshold_demotion = threshold_demotion
        #: the threshold move last proposed (key, +1/-1) and, for each threshold whose last accepted
        #: move is known, its direction (the editor's own proposals only)
        self._last_move: tuple[str, int, str] | None = None
        self._directions: dict[str, int] = {}
        #: (KB sha|threshold key, direction) whose rejected move was followed by a smaller one
        self._bisected: set[tuple[str, int]] = set()
        #: (KB sha, evidence digest, threshold directions) -> sites, their states and decisions, candidates (last round's only)
        self._generated: dict = {}

    # ---------------------------------------------------------------- file access (logged)
    def _read(self, rnd: Round, path: Path) -> str:
        path = Path(path).resolve()
        root = rnd.sandbox.root.resolve()
        if root not in path.parents:
            raise EditorError(f"search editor: refusing to read {path} outside the run directory")
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as e:
            self.access_log.append({"round": rnd.number, "path": str(path), "bytes": None, "error": e.strerror})
            raise EditorError(f"search editor: cannot read {path}: {e.strerror}") from None
        self.access_log.append({"round": rnd.number, "path": str(path), "bytes": len(text)})
        return text

    def _log_access(self, rnd: Round) -> None:
        try:
            with open(rnd.sandbox.root / "editor_access.jsonl", "a", encoding="utf-8") as f:
                for row in self.access_log:
                    if row["round"] == rnd.number:
                        f.write(json.dumps(row, sort_keys=True) + "\n")
        except OSError:
            pass

    # ---------------------------------------------------------------- one round
    def _learn(self, feedback: str) -> None:
        """The gate's decision on the last proposal: an acceptance halves the demotions (and a
        threshold moved that way keeps going); a rejection demotes the kind, except that a
        rejected threshold move is first followed by the smaller move the same way."""
        if self._last_kind is not None:
            if feedback.startswith("accepted"):
                self._penalty = {k: v // 2 for k, v in self._penalty.items() if v // 2}
                self._key_penalty = {k: v // 2 for k, v in self._key_penalty.items() if v // 2}
                if self._last_move is not None:
                    self._directions[self._last_move[2]] = self._last_move[1]
            elif self._last_move is not None and self._last_move[:2] not in self._bisected:
                # a rejected threshold move: once per threshold, direction and KB, try the
                # smaller move that way (bisection) before demoting thresholds
                self._bisected.add(self._last_move[:2])
                self._directions[self._last_move[2]] = self._last_move[1]
            else:
                if self._last_move is not None and self.threshold_demotion == "key":
                    t_key = self._last_move[2]
                    self._key_penalty[t_key] = self._key_penalty.get(t_key, 0) + PENALTY
                else:
                    self._penalty[self._last_kind] = self._penalty.get(self._last_kind, 0) + PENALTY
                    if self._last_key is not None and self.key_penalty:
                        self._key_penalty[self._last_key] = self._key_penalty.get(self._last_key, 0) + self.key_penalty
                if self._last_move is not None:
                    self._directions.pop(self._last_move[2], None)  # that way no longer gains: back to both ways
            self._last_kind = None
            self._last_key = None
            self._last_move = None

    def propose(self, rnd: Round) -> dict | None:
        t0 = time.perf_counter()
        kb = kb_from_text(self._read(rnd, rnd.sandbox.kb_path), "kb/active.kb")
        points_path = rnd.sandbox.root / "summaries" / FILE_NAME
        points = read_points(self._read(rnd, points_path)) if points_path.exists() else []
        self._log_access(rnd)
        self._learn(rnd.feedback)
        row = {"round": rnd.number, "points": len(points), "generated": 0, "screened": 0, "no_change": 0, "apply_failed": 0, "already_tried": 0}
        self.stats.append(row)
        if not any(p.reason not in ("progress", "kept") for p in points):
            row["wall_s"] = round(time.perf_counter() - t0, 3)
            return None
        sha = kb_sha(kb)
        # what was tried and screened holds for this KB *and* this evidence: a loop that changes
        # which bank is its focus (evolve's rotate) shows the same KB with other failures
        evid = hashlib.sha256("".join(json.dumps(p.to_json(), sort_keys=True) for p in points).encode()).hexdigest()[:16]
        gkey = (sha, evid, tuple(sorted(self._directions.items())))
        if gkey not in self._generated:  # the same KB and evidence as last round (a rejection): reuse
            self._generated = {gkey: self._sites_and_candidates(kb, points)}
        sites, states, before, n_fail, cands, kept = self._generated[gkey]
        if self._key_penalty:
            # an entry's demotion also orders the candidates of its kind: the quota takes the
            # first passing candidate of a kind, which would otherwise be the demoted entry's again
            cands = sorted(cands, key=lambda c: c.rank + self._key_penalty.get(c.diff["key"], 0))
        row["generated"] = len(cands)
        row["kept_points"] = len(kept[0])
        passing: list[tuple] = []
        screened: dict = {}
        passed: dict = {}
        # first pass: at most kind_screen candidates of each kind; when none of them passes,
        # further passes allow 4x and 16x as many of each kind (up to max_screen in all)
        for limit in (self.kind_screen, 4 * self.kind_screen, 16 * self.kind_screen):
            for idx, c in enumerate(cands):
                if row["screened"] >= self.max_screen or (limit != self.kind_screen and passing):
                    break
                key = (f"{sha}:{evid}", c.digest())
                if key in self._tried:
                    if limit == self.kind_screen:
                        row["already_tried"] += 1
                    continue
                # thresholds: a quota and a screening limit per threshold (2 values each in the
                # first pass), so the score compares the moves of every threshold reached; guard
                # edits and priority moves: per rule (the kind screens at most KIND_CAP x as many)
                if c.kind == "threshold":
                    qk, lim = (c.kind, c.diff["key"]), 2 * (limit // self.kind_screen)
                elif self.per_rule and c.kind in (PER_RULE_KINDS if self.per_rule == 1 else PER_RULE_GUARD_KINDS):
                    qk, lim = (c.kind, c.diff["key"]), limit
                    if screened.get(c.kind, 0) >= KIND_CAP * limit:
                        continue
                else:
                    qk, lim = c.kind, limit
                # with safe_quota the quota counts safe candidates only: an unsafe one (it changes a
                # decision of a successful episode) does not end the screening of its kind
                if passed.get(qk, 0) >= self.quota or screened.get(qk, 0) >= lim:
                    continue
                if key in self._screen_cache:
                    changed, acted, moved, lost, more = self._screen_cache[key]
                else:
                    row["screened"] += 1
                    screened[qk] = screened.get(qk, 0) + 1
                    if qk != c.kind:
                        screened[c.kind] = screened.get(c.kind, 0) + 1
                    changed, acted, moved, lost, more = self._screen(kb, c, states, before, n_fail, kept)
                    self._screen_cache[key] = (changed, acted, moved, lost, more)
                if changed is None:
                    row["apply_failed"] += 1
                    self._tried.add(key)
                elif not any(sites[i].point.reason != "progress" for i in changed):
                    row["no_change"] += 1
                    self._tried.add(key)
                else:
                    if moved and self.safe_quota:
                        if passed.get((qk, "unsafe"), 0) >= self.quota:
                            continue
                        passed[(qk, "unsafe")] = passed.get((qk, "unsafe"), 0) + 1
                    else:
                        passed[qk] = passed.get(qk, 0) + 1
                    site_eps = {sites[i].point.episode_id for i in changed if sites[i].point.reason != "progress"}
                    episodes = len(site_eps)
                    # a decision that made progress is harmed when its action changes (not only its arguments)
                    harmed = sum(1 for i in acted if sites[i].point.reason == "progress")
                    # a successful episode whose action changes at a kept point may be lost; a
                    # candidate that changes no kept decision at all provably keeps every one (safe)
                    unsafe = 1 if moved else 0
                    rank = c.rank + self._penalty.get(c.kind, 0) + self._key_penalty.get(c.diff["key"], 0) + self.unsafe_rank * unsafe
                    # ties: more failed episodes changed at any failure point of the evidence first
                    passing.append((rank, unsafe, LOST_WEIGHT * len(lost) + harmed - episodes, -len(site_eps | more), idx, c, changed, moved, lost, more))
            if passing:
                break
        row["wall_s"] = round(time.perf_counter() - t0, 3)
        if not passing:
            return None
        _rank, _unsafe, _score, _all, _idx, c, changed, moved, lost, more = min(passing, key=lambda t: t[:5])
        _neg = -len({sites[i].point.episode_id for i in changed if sites[i].point.reason != "progress"} | more)
        self._last_kind = c.kind
        self._last_key = None if c.kind == "threshold" else c.diff["key"]
        if c.kind == "threshold":
            t = kb.get(c.diff["key"])
            self._last_move = (f"{sha}|{t.key}", 1 if c.diff["payload"]["value"] > t.value else -1, t.key)
        self._tried.add((f"{sha}:{evid}", c.digest()))
        diff = dict(c.diff)
        diff["evidence"] = sorted({sites[i].point.episode_id for i in changed})[:8]
        kept_note = ""
        if kept[0]:
            n_kept = len(set(kept[2]))
            kept_note = f"; safe on {n_kept} successful episodes" if not moved else f"; changes decisions of {len(moved)} of {n_kept} successful episodes ({len(lost)} may be lost)"
        diff["expected_effect"] = f"changes the action at {len(changed)} of {len(sites)} failure points ({-_neg} episodes){kept_note}"
        row.update(proposed=c.kind, rank=c.rank, changed_points=len(changed), changed_episodes=-_neg, kept_moved=len(moved), kept_lost=len(lost))
        self.proposals.append(diff)
        return diff

    def _sites_and_candidates(self, kb, points: list[FailurePoint]) -> tuple:
        base = Engine(check(kb))
        sites: list[Site] = []
        states: list[State] = []
        keep = [p for p in points if p.reason == "progress"][: self.max_sites]
        spread = _spread([p for p in points if p.reason not in ("progress", "kept")], self.max_sites)
        for p in spread + keep:
            st = State.of(p.facts, p.prev)
            try:
                d = base.decide(st, why_not=True)
            except KintsugiError:
                continue
            sites.append(Site(p, d))
            states.append(st)
        before = [outcome(base, st) for st in states]
        n_fail = sum(1 for s in sites if s.point.reason != "progress")  # _spread's points come first
        # kept points (states of successful episodes): decided without why-not, never candidate sources
        k_states, k_before, k_eps = _decided(base, [p for p in points if p.reason == "kept"])
        # the other failure points (beyond max_sites): decided only to count the failed episodes a candidate changes
        taken = {id(p) for p in spread}
        x_states, x_before, x_eps = _decided(base, [p for p in points if p.reason not in ("progress", "kept") and id(p) not in taken])
        return sites, states, before, n_fail, self._order(generate(kb, sites, self._directions)), (k_states, k_before, k_eps, x_states, x_before, x_eps)

    def prescreen(self, kb, cand: Candidate, states: list[State], before: list[tuple], n_fail: int | None = None) -> list[int] | None:
        """Indices of the failure states where the candidate decides differently (status, action,
        the primitive calls with their arguments, the fields carried over: a move of a gain
        changes the calls of the same action); None if it does not apply. ``before`` holds the
        incumbent's :func:`.quick.outcome` on each state. With ``n_fail`` (the first n_fail states are failure points, the rest progress points),
        the progress points are decided only when some failure point changed."""
        return self._screen(kb, cand, states, before, n_fail)[0]

    def _screen(self, kb, cand: Candidate, states: list[State], before: list[tuple], n_fail: int | None = None, kept: tuple | None = None) -> tuple:
        """(states decided differently, those where the status or action changed, successful
        episodes with a kept state decided differently, those where the status or action changed
        there); all None if the candidate does not apply. Progress and kept points are decided
        only when some failure point changed; an episode's kept states stop at its first action change."""
        try:
            new, _audit = apply(kb, parse_diff(cand.diff))
            engine = Engine(check(new))
        except KintsugiError:
            return None, None, None, None, None
        changed, acted = [], []
        for i, st in enumerate(states):
            o = outcome(engine, st)
            if o != before[i]:
                changed.append(i)
                if o[:2] != before[i][:2]:
                    acted.append(i)
            if n_fail is not None and i + 1 == n_fail and not changed:
                break
        moved: list[str] = []
        lost: list[str] = []
        more: set[str] = set()
        if kept is not None and any(i < (n_fail if n_fail is not None else len(states)) for i in changed):
            k_states, k_before, k_eps, x_states, x_before, x_eps = kept
            for st, b, ep in zip(x_states, x_before, x_eps):
                if ep not in more and outcome(engine, st) != b:
                    more.add(ep)
            for st, b, ep in zip(k_states, k_before, k_eps):
                if lost and lost[-1] == ep:
                    continue
                try:
                    o = outcome(engine, st)
                except KintsugiError:
                    o = None
                if o != b:
                    if not moved or moved[-1] != ep:
                        moved.append(ep)
                    if o is None or o[:2] != b[:2]:
                        lost.append(ep)
        return changed, acted, moved, lost, more

    def _order(self, cands: list[Candidate]) -> list[Candidate]:
        rng = random.Random(self.seed)
        if self.seed == 0:
            return cands
        groups: dict[tuple[int, str], list[Candidate]] = {}
        for c in cands:
            groups.setdefault((c.rank, c.kind), []).append(c)
        out: list[Candidate] = []
        first: dict[tuple[int, str], int] = {}
        for i, c in enumerate(cands):
            first.setdefault((c.rank, c.kind), i)
        for k in sorted(groups, key=lambda k: (k[0], first[k])):
            g = groups[k]
            rng.shuffle(g)
            out += g
        return out

    def accounting(self) -> dict:
        out = super().accounting()
        out.update(seed=self.seed, rounds=self.stats, files_read=len(self.access_log))
        return out


def _decided(engine: Engine, points: list[FailurePoint]) -> tuple[list[State], list[tuple], list[str]]:
    """The points' states, the engine's :func:`.quick.outcome` on each and their episodes (a
    point the engine cannot decide is left out, as a failure site is)."""
    states, before, eps = [], [], []
    for p in points:
        st = State.of(p.facts, p.prev)
        try:
            o = outcome(engine, st)
        except KintsugiError:
            continue
        states.append(st)
        before.append(o)
        eps.append(p.episode_id)
    return states, before, eps


def _spread(points: list[FailurePoint], n: int) -> list[FailurePoint]:
    """At most n points, diverse: grouped by reason (last progress, last step, invalid, effect,
    monitor) and, within a reason, by the rule and action there; taken round-robin over the
    reasons and, within a reason, over its groups in evidence order (every reason gets a site
    before any gets two, and episodes that fail the same way give one site each first)."""
    order = {"last_progress": 0, "last": 1, "invalid": 2, "effect": 2, "monitor": 3}
    by_reason: dict[tuple, dict[tuple, list[FailurePoint]]] = {}
    for p in points:
        by_reason.setdefault((order[p.reason], p.reason), {}).setdefault((p.rule or "", p.action or ""), []).append(p)
    return round_robin([round_robin(list(by_reason[r].values())) for r in sorted(by_reason)])[:n]


def parse_spec(arg: str) -> SearchEditor:
    """``search`` or ``search:seed=N,max_screen=M,max_sites=K,key_penalty=R,threshold_demotion=key``."""
    opts: dict = {}
    ints = ("seed", "max_screen", "max_sites", "quota", "kind_screen", "unsafe_rank", "per_rule", "safe_quota", "key_penalty")
    for part in filter(None, (p.strip() for p in arg.split(","))):
        k, eq, v = part.partition("=")
        if not eq or k not in ints + ("threshold_demotion",):
            raise EditorError(
                f"search editor option {part!r}: use seed=N, max_screen=N, max_sites=N, quota=N, kind_screen=N, unsafe_rank=N, per_rule=0|1|2, key_penalty=N, threshold_demotion=kind|key"
            )
        if k == "threshold_demotion":
            opts[k] = v  # the constructor says what it accepts
            continue
        try:
            opts[k] = int(v)
        except ValueError:
            raise EditorError(f"search editor option {k} must be an integer, got {v!r}") from None
    return SearchEditor(opts.pop("seed", 0), **opts)
