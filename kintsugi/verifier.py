"""The verifier gate: a candidate KB is accepted only if

    it type-checks,  M_protect(K') >= M_protect(K),  and
    M_focus(K') > M_focus(K)  or  (M_focus(K') == M_focus(K) and H_focus(K') > H_focus(K))

with the health branch disabled when no health metric is declared. Gates run in this
order and the first that fails classifies the rejection: ``apply_failed`` (does not
type-check), ``execution_failed`` (smoke episodes: the KB loads, rules fire, actions
bind), ``budget_exceeded`` (a smoke or evaluation rollout of the candidate ran out of its
grounding or episode budget where the current KB did not), ``focused_failed``,
``regression_failed``.

Metrics come from per-episode records whose success is the environment's own signal.
"""

from __future__ import annotations

import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

from . import ir
from .checker import check
from .domain import BankOptions, EpisodeSpec
from .engine import Engine
from .errors import DomainError, KBError, KintsugiError
from .registry import get_domain
from .runner import EpisodeRecord, run_bank, run_episode
from .syntax import format_kb

#: declared health metrics: higher is better, computed from per-episode records
HEALTH_METRICS: dict[str, Callable[[list[EpisodeRecord]], float]] = {
    "steps": lambda rs: -sum(r.steps for r in rs) / max(1, len(rs)),
    "solved_steps": lambda rs: -sum(r.steps for r in rs if r.success) / max(1, sum(r.success for r in rs)),
    "invalid_actions": lambda rs: -sum(r.invalid_actions for r in rs) / max(1, len(rs)),
    "recovery_firings": lambda rs: -sum(r.recovery_firings for r in rs) / max(1, len(rs)),
}
FOCUS_METRICS = ("success",)


@dataclass(frozen=True)
class Bank:
    """A named set of episodes: domain + bank name (episode ids/seeds and horizon come from it)."""

    domain: str
    name: str
    limit: int | None = None
    #: typed bank options (split, episodes per task, s0); ``limit`` above wins over ``options.limit``
    options: BankOptions = BankOptions()

    def _options(self) -> BankOptions:
        return BankOptions(self.options.split, self.options.episodes, self.limit or self.options.limit, self.options.s0)

    def specs(self) -> list[EpisodeSpec]:
        return get_domain(self.domain).specs(self.name, self._options())

    def split(self) -> str:
        """The name of the split this bank's episodes come from (see ``Domain.split_of``)."""
        return get_domain(self.domain).split_of(self.name, self._options())

    def heldout(self) -> bool:
        return get_domain(self.domain).is_heldout(self.name, self._options())


class HeldoutRefused(DomainError):
    """A held-out bank named as a focus or protect bank without ``--allow-heldout``."""


def guard_heldout(focus: Bank, protect: Bank, allow_heldout: bool) -> None:
    """Refuse to tune on held-out data unless it was asked for explicitly."""
    if allow_heldout:
        return
    for role, bank in (("focus", focus), ("protect", protect)):
        if bank.heldout():
            raise HeldoutRefused(
                f"the {role} bank {bank.name!r} of {bank.domain} is on the held-out split {bank.split()!r}: "
                "held-out data is for reporting, not for tuning. Pick a train/dev bank, or pass --allow-heldout "
                "to do this deliberately (the run's manifest records it)."
            )


@dataclass
class Metrics:
    bank: str
    solved: int
    total: int
    health: float | None = None
    mean_steps: float | None = None
    invalid_actions: int = 0
    recovery_firings: int = 0
    failed_ids: list[str] = field(default_factory=list)

    @property
    def success(self) -> int:
        return self.solved

    def as_dict(self) -> dict:
        return asdict(self)


def measure(records: list[EpisodeRecord], bank: str, health: str | None) -> Metrics:
    solved = [r for r in records if r.success]
    return Metrics(
        bank=bank,
        solved=len(solved),
        total=len(records),
        health=HEALTH_METRICS[health](records) if health else None,
        mean_steps=round(sum(r.steps for r in solved) / len(solved), 3) if solved else None,
        invalid_actions=sum(r.invalid_actions for r in records),
        recovery_firings=sum(r.recovery_firings for r in records),
        failed_ids=[r.episode_id for r in records if not r.success],
    )


def accepts(protect_old: int, protect_new: int, focus_old: int, focus_new: int, health_old: float | None, health_new: float | None) -> tuple[bool, str]:
    """The acceptance rule, exactly; returns (accepted, rejection reason or '')."""
    if focus_new > focus_old:
        focus_ok = True
    elif focus_new == focus_old and health_old is not None and health_new is not None and health_new > health_old:
        focus_ok = True
    else:
        focus_ok = False
    if not focus_ok:
        return False, "focused_failed"
    if protect_new < protect_old:
        return False, "regression_failed"
    return True, ""


@dataclass
class Verdict:
    accepted: bool
    reason: str  # "" when accepted, else apply_failed | execution_failed | budget_exceeded | focused_failed | regression_failed
    message: str = ""
    focus_before: Metrics | None = None
    focus_after: Metrics | None = None
    protect_before: Metrics | None = None
    protect_after: Metrics | None = None
    eval_episodes: int = 0

    def as_dict(self) -> dict:
        return {
            "accepted": self.accepted,
            "reason": self.reason,
            "message": self.message,
            "focus_before": self.focus_before.as_dict() if self.focus_before else None,
            "focus_after": self.focus_after.as_dict() if self.focus_after else None,
            "protect_before": self.protect_before.as_dict() if self.protect_before else None,
            "protect_after": self.protect_after.as_dict() if self.protect_after else None,
            "eval_episodes": self.eval_episodes,
        }

    def render(self) -> str:
        head = "ACCEPTED" if self.accepted else f"REJECTED ({self.reason})"
        lines = [f"verdict: {head}"]
        if self.message:
            lines.append(f"  {self.message}")
        for label, a, b in (("focus", self.focus_before, self.focus_after), ("protect", self.protect_before, self.protect_after)):
            if a is not None and b is not None:
                h = f", health {a.health:.3f} -> {b.health:.3f}" if a.health is not None and b.health is not None else ""
                lines.append(f"  {label:<8} {a.bank}: solved {a.solved}/{a.total} -> {b.solved}/{b.total}{h}")
        lines.append(f"  evaluation episodes: {self.eval_episodes}")
        return "\n".join(lines)


class Verifier:
    """Runs the gates for one domain; caches the metrics of KB versions it has seen."""

    #: the focus bank's successful episodes keep a light log of their states (the search
    #: editor's ``kept`` points); the protect bank's never do
    keep_states = True

    def __init__(self, domain: str, focus: Bank, protect: Bank, *, health: str | None = None, smoke: int = 3, workers: int = 1, allow_heldout: bool = False, backend=None):
        if health is not None and health not in HEALTH_METRICS:
            raise KintsugiError(f"unknown health metric {health!r} (known: {', '.join(HEALTH_METRICS)})")
        guard_heldout(focus, protect, allow_heldout)
        self.allow_heldout = allow_heldout
        self.domain = domain
        self.focus = focus
        self.protect = protect
        self.health = health
        self.smoke = smoke
        self.workers = workers
        #: a kintsugi.backends.BackendConfig (backend, workers, budgets); default: local pool with ``workers``
        self.backend = backend
        self._cache: dict[tuple[str, str], tuple[Metrics, int]] = {}
        #: per-episode records of every (KB text, bank) evaluated, for failure summaries
        self.records: dict[tuple[str, str], list[EpisodeRecord]] = {}

    def _backend(self):
        from .backends import BackendConfig

        return self.backend if self.backend is not None else BackendConfig(workers=max(1, self.workers))

    @staticmethod
    def _key(text: str, bank: Bank) -> tuple[str, str]:
        return (text, bank.name) if bank.options == BankOptions() else (text, f"{bank.name}{bank.options}")

    def _evaluate(self, kb: ir.KB, bank: Bank) -> tuple[Metrics, int]:
        text = format_kb(kb)
        key = self._key(text, bank)
        if key in self._cache:
            return self._cache[key][0], 0
        specs = bank.specs()
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "kb.kb"
            path.write_text(text, encoding="utf-8")
            records = run_bank(self.domain, specs, str(path), progress=False, backend=self._backend(), keep_states=self.keep_states and bank is self.focus)
        m = measure(records, bank.name, self.health)
        self._cache[key] = (m, len(specs))
        self.records[key] = records
        return m, len(specs)

    def drop_stateless(self, kb: ir.KB, bank: Bank) -> bool:
        """Forget ``kb``'s measurement of ``bank`` when its successful episodes were run without
        their states kept (as the protect bank's are), so the next evaluation re-runs them with
        the states; for a loop that makes the protect bank the focus. True if one was dropped."""
        key = self._key(format_kb(kb), bank)
        recs = self.records.get(key)
        if not self.keep_states or recs is None or not any(r.success and not r.kept_states for r in recs):
            return False
        self._cache.pop(key, None)
        self.records.pop(key, None)
        return True

    def smoke_gate(self, kb: ir.KB) -> str:
        """'' when n focus episodes run: the KB loads, rules fire, actions bind; else a message."""
        return self._smoke(kb)[1]

    def _smoke(self, kb: ir.KB) -> tuple[str, str]:
        """('', '') or (rejection reason, message) from the smoke episodes."""
        engine = Engine(check(kb))
        domain = get_domain(self.domain)
        for spec in self.focus.specs()[: self.smoke]:
            rec = run_episode(engine, domain, spec, budgets=self._backend().budgets)
            if rec.error:
                return ("budget_exceeded" if rec.error_kind == "budget" else "execution_failed"), f"episode {spec.episode_id}: {rec.error}"
            if rec.steps == 0 and not rec.success:
                return "execution_failed", f"episode {spec.episode_id}: no rule fired on the first state"
        return "", ""

    def _over_budget(self, base: ir.KB, candidate: ir.KB) -> str:
        """Episodes where the candidate ran out of a budget and the current KB did not."""
        bt, ct = format_kb(base), format_kb(candidate)
        lines = []
        for bank in (self.focus, self.protect):
            before = {r.episode_id: r for r in self.records.get(self._key(bt, bank), [])}
            for r in self.records.get(self._key(ct, bank), []):
                b = before.get(r.episode_id)
                if r.error_kind == "budget" and (b is None or b.error_kind != "budget"):
                    lines.append(f"{bank.name} episode {r.episode_id}: {r.error}")
        if not lines:
            return ""
        more = f" (and {len(lines) - 3} more)" if len(lines) > 3 else ""
        return f"{len(lines)} rollout(s) of the candidate exceeded a budget{more}:\n  " + "\n  ".join(lines[:3])

    def precheck(self, candidate: ir.KB) -> tuple[Verdict | None, int]:
        """The checks before any measurement: the candidate type-checks and passes the smoke
        bank. (a rejection or None, episodes spent)."""
        try:
            check(candidate)
        except KBError as e:
            return Verdict(False, "apply_failed", e.render()), 0
        try:
            reason, msg = self._smoke(candidate)
        except KintsugiError as e:
            reason, msg = "execution_failed", str(e)
        if msg:
            return Verdict(False, reason, msg, eval_episodes=self.smoke), self.smoke
        return None, self.smoke

    def verify(self, base: ir.KB, candidate: ir.KB) -> Verdict:
        rejected, episodes = self.precheck(candidate)
        if rejected is not None:
            return rejected
        fb, n1 = self._evaluate(base, self.focus)
        fa, n2 = self._evaluate(candidate, self.focus)
        pb, n3 = self._evaluate(base, self.protect)
        pa, n4 = self._evaluate(candidate, self.protect)
        episodes += n1 + n2 + n3 + n4
        over = self._over_budget(base, candidate)
        if over:
            return Verdict(False, "budget_exceeded", over, fb, fa, pb, pa, episodes)
        ok, reason = accepts(pb.solved, pa.solved, fb.solved, fa.solved, fb.health, fa.health)
        message = {
            "focused_failed": "the focused bank did not improve" + (" (nor did the declared health metric at equal success)" if self.health else ""),
            "regression_failed": "the protected bank regressed",
        }.get(reason, "")
        return Verdict(ok, reason, message, fb, fa, pb, pa, episodes)
