"""An in-process verifier for repair runs: the same gate, cheaper rollouts.

:class:`LocalVerifier` is a :class:`kintsugi.verifier.Verifier` that

* runs episodes in this process, one after the other, with the KB compiled once from its
  IR (the local backend starts a worker pool and re-parses the KB file for every
  evaluation: about 1.2 s of a kitchen evaluation whose 30 episodes take 0.2 s);
* keeps, for the focus bank's successful episodes, a light log of the states decided (no
  proofs; :func:`kintsugi.episode.run_episode` ``keep_states``): the loop writes them as
  ``kept`` points for the search editor. The protect bank's rollouts keep nothing;
* stops a candidate's rollout on a bank as soon as it cannot pass the gate there. On the
  focus bank the episodes the incumbent failed are run first; once the candidate's
  successes plus the episodes still to run cannot exceed the incumbent's successes, it is
  rejected (``focused_failed``; with a health metric declared, only once it cannot even
  tie). On the protect bank it is rejected (``regression_failed``) once it cannot reach
  the incumbent's successes. The message says after how many episodes.

An accepted candidate is always measured completely on both banks, so the acceptance
decision is the base gate's on complete measurements; a candidate rejected early would
have been rejected by the complete measurement too (the bound is exact: every remaining
episode counted as solved). Only complete measurements are cached and kept as records
(the loop's failure points come from them).

No isolation: an environment that hangs is not killed (the episode wall budget is still
checked between steps). Meant for the deterministic, fast domains of the repair benchmark
with ``--workers 1``.
"""

from __future__ import annotations

from kintsugi import ir
from kintsugi.checker import check
from kintsugi.engine import Engine
from kintsugi.errors import KintsugiError
from kintsugi.registry import get_domain
from kintsugi.runner import EpisodeRecord, run_episode
from kintsugi.syntax import format_kb
from kintsugi.verifier import Bank, Metrics, Verdict, Verifier, accepts, measure


class LocalVerifier(Verifier):
    def __init__(self, *args, early_stop: bool = True, keep_states: bool = True, **kw):
        super().__init__(*args, **kw)
        self.early_stop = early_stop
        #: the focus bank's successful episodes keep a light log of their states (the loop's
        #: ``kept`` points: decisions a candidate should not change); never the protect bank's
        self.keep_states = keep_states
        #: candidates rejected before their measurement was complete: (bank, episodes run, of)
        self.stopped_early: list[tuple[str, int, int]] = []
        self._engines: dict[str, Engine] = {}

    def _engine(self, kb: ir.KB, text: str) -> Engine:
        eng = self._engines.get(text)
        if eng is None:
            if len(self._engines) > 8:
                self._engines.clear()
            eng = self._engines[text] = Engine(check(kb))
        return eng

    def _rollout(self, kb: ir.KB, bank: Bank, order: list[int] | None = None, stop=None) -> tuple[list[EpisodeRecord], bool]:
        """(records in bank order, complete?)."""
        text = format_kb(kb)
        specs = bank.specs()
        engine = self._engine(kb, text)
        domain = get_domain(self.domain)
        budgets = self._backend().budgets
        idx = order if order is not None else list(range(len(specs)))
        got: dict[int, EpisodeRecord] = {}
        keep = self.keep_states and bank is self.focus
        for n, i in enumerate(idx):
            got[i] = run_episode(engine, domain, specs[i], budgets=budgets, keep_states=keep)
            if stop is not None and n + 1 < len(idx) and stop(list(got.values()), len(idx) - n - 1):
                return [got[i] for i in sorted(got)], False
        return [got[i] for i in range(len(specs))], True

    def _evaluate(self, kb: ir.KB, bank: Bank) -> tuple[Metrics, int]:
        key = self._key(format_kb(kb), bank)
        if key in self._cache:
            return self._cache[key][0], 0
        records, _ = self._rollout(kb, bank)
        return self._store(key, records, bank), len(records)

    def _store(self, key, records: list[EpisodeRecord], bank: Bank) -> Metrics:
        m = measure(records, bank.name, self.health)
        self._cache[key] = (m, len(records))
        self.records[key] = records
        return m

    def _measure_candidate(self, base_m: Metrics, cand: ir.KB, bank: Bank, role: str) -> tuple[Metrics, int, bool, list[EpisodeRecord]]:
        key = self._key(format_kb(cand), bank)
        if key in self._cache:
            return self._cache[key][0], 0, True, self.records[key]
        if not self.early_stop:
            m, n = self._evaluate(cand, bank)
            return m, n, True, self.records[key]
        failed = set(base_m.failed_ids)
        specs = bank.specs()
        order = [i for i, s in enumerate(specs) if s.episode_id in failed] + [i for i, s in enumerate(specs) if s.episode_id not in failed]
        target = base_m.solved
        if role == "focus":
            tie_ok = self.health is not None
            stop = lambda recs, left: sum(r.success for r in recs) + left < target + (0 if tie_ok else 1)  # noqa: E731
        else:
            stop = lambda recs, left: sum(r.success for r in recs) + left < target  # noqa: E731
        records, complete = self._rollout(cand, bank, order, stop)
        if complete:
            return self._store(key, records, bank), len(records), True, records
        return measure(records, bank.name, self.health), len(records), False, records

    def verify(self, base: ir.KB, candidate: ir.KB) -> Verdict:
        rejected, episodes = self.precheck(candidate)
        if rejected is not None:
            return rejected
        fb, n1 = self._evaluate(base, self.focus)
        episodes += n1
        try:
            fa, n2, complete, frecs = self._measure_candidate(fb, candidate, self.focus, "focus")
        except KintsugiError as e:
            return Verdict(False, "execution_failed", str(e), fb, eval_episodes=episodes)
        episodes += n2
        over = self._over(base, self.focus, frecs)
        if over:
            return Verdict(False, "budget_exceeded", over, fb, fa, eval_episodes=episodes)
        if not complete:
            self.stopped_early.append((self.focus.name, n2, fb.total))
            return Verdict(False, "focused_failed", f"the focused bank did not improve (stopped after {n2} of {fb.total} episodes: {fa.solved} solved, it could no longer beat {fb.solved})", fb, fa, eval_episodes=episodes)
        ok, reason = accepts(0, 0, fb.solved, fa.solved, fb.health, fa.health)
        if not ok:
            return Verdict(False, reason, "the focused bank did not improve" + (" (nor did the declared health metric at equal success)" if self.health else ""), fb, fa, eval_episodes=episodes)
        pb, n3 = self._evaluate(base, self.protect)
        pa, n4, complete, precs = self._measure_candidate(pb, candidate, self.protect, "protect")
        episodes += n3 + n4
        over = self._over(base, self.protect, precs)
        if over:
            return Verdict(False, "budget_exceeded", over, fb, fa, pb, pa, episodes)
        if not complete:
            self.stopped_early.append((self.protect.name, n4, pb.total))
            return Verdict(False, "regression_failed", f"the protected bank regressed (stopped after {n4} of {pb.total} episodes: it could no longer reach {pb.solved})", fb, fa, pb, pa, episodes)
        ok, reason = accepts(pb.solved, pa.solved, fb.solved, fa.solved, fb.health, fa.health)
        message = {"focused_failed": "the focused bank did not improve", "regression_failed": "the protected bank regressed"}.get(reason, "")
        return Verdict(ok, reason, message, fb, fa, pb, pa, episodes)

    def _over(self, base: ir.KB, bank: Bank, records: list[EpisodeRecord]) -> str:
        before = {r.episode_id: r for r in self.records.get(self._key(format_kb(base), bank), [])}
        lines = [f"{bank.name} episode {r.episode_id}: {r.error}" for r in records if r.error_kind == "budget" and (before.get(r.episode_id) is None or before[r.episode_id].error_kind != "budget")]
        if not lines:
            return ""
        more = f" (and {len(lines) - 3} more)" if len(lines) > 3 else ""
        return f"{len(lines)} rollout(s) of the candidate exceeded a budget{more}:\n  " + "\n  ".join(lines[:3])
