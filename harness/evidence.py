"""Failure points: the decisions where failed episodes went wrong, as data an editor can re-decide.

From the runner's failed-episode step logs (every step's state, rule, action, feedback)
this picks, per failed episode, the steps that matter:

* ``last``: the final decision (no action, a wrong ``done``, or the last action at the horizon);
* ``last_progress``: the last step whose observation held a fact never seen before in the
  episode (after it the policy made no progress);
* ``invalid``: the first and the last action the environment reported as having no effect;
* ``effect``: the decision right after the first step whose operator effects did not hold
  (L3: the state where a monitor on ``failed_effect`` would act);
* ``monitor``: the first step a monitor or recovery rule fired;
* ``progress``: a few earlier decisions whose next observation held something new. These
  went right; an edit that changes them is suspect (the search editor scores it down).

And from the successful episodes of the same bank, when their states were kept (a light
log, :func:`kintsugi.episode.run_episode` ``keep_states``):

* ``kept``: the decisions of a successful episode, every one of its states (whole
  episodes, spread over the families, up to a cap). The environments are deterministic
  per seed, so an edit that decides the same on every state of a successful episode
  provably still solves it; one that changes a decision there may lose it.

Each point keeps the state (raw facts and previous-step fields) so a candidate KB can be
asked what it would do there. Nothing here reads a KB.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from kintsugi.runner import EpisodeRecord

MAX_EPISODES = 24
MAX_POINTS = 4
#: at most this many ``kept`` points (states of successful episodes) per bank
MAX_KEPT = 300
FILE_NAME = "failure_points.jsonl"


@dataclass(frozen=True)
class FailurePoint:
    episode_id: str
    family: str
    step: int
    reason: str  # last | last_progress | invalid | effect | monitor | progress (a decision that made progress: keep it) | kept (a state of a successful episode)
    status: str
    rule: str | None
    action: str | None
    facts: tuple
    prev: tuple

    def __post_init__(self) -> None:
        if self.reason not in ("last", "last_progress", "invalid", "effect", "monitor", "progress", "kept"):
            raise ValueError(f"unknown failure-point reason {self.reason!r}")

    def to_json(self) -> dict:
        return {
            "episode_id": self.episode_id, "family": self.family, "step": self.step, "reason": self.reason, "status": self.status,
            "rule": self.rule, "action": self.action, "facts": [list(f) for f in self.facts], "prev": [list(f) for f in self.prev],
        }

    @staticmethod
    def from_json(d: dict) -> "FailurePoint":
        return FailurePoint(
            d["episode_id"], d.get("family", ""), int(d["step"]), d["reason"], d.get("status", "action"), d.get("rule"), d.get("action"),
            tuple(tuple(f) for f in d.get("facts", [])), tuple(tuple(f) for f in d.get("prev", [])),
        )


def _fact_key(f) -> str:
    return json.dumps(f, sort_keys=True)


def episode_points(rec: EpisodeRecord, limit: int = MAX_POINTS, progress: int = 3) -> list[FailurePoint]:
    log = [s for s in rec.steps_log if "state" in s]
    if rec.success or not log:
        return []
    picks: list[tuple[int, str]] = [(len(log) - 1, "last")]
    seen: set[str] = set()
    last_new = None
    productive: list[int] = []  # decisions whose next observation held something new
    for i, s in enumerate(log):
        new = {_fact_key(f) for f in s["state"].get("facts", [])} - seen
        if new and i > 0:
            last_new = i
            productive.append(i - 1)
        seen |= new
    if last_new is not None:
        picks.append((last_new, "last_progress"))
    invalid = [i for i, s in enumerate(log) if s.get("invalid")]
    if invalid:
        picks += [(invalid[0], "invalid"), (invalid[-1], "invalid")]
    effect = [i + 1 for i, s in enumerate(log) if s.get("effect_failed") and i + 1 < len(log)]
    if effect:
        picks.append((effect[0], "effect"))
    monitor = [i for i, s in enumerate(log) if str(s.get("rule") or "").startswith("L5.")]
    if monitor:
        picks.append((monitor[0], "monitor"))
    early = [i for i in productive if last_new is None or i < last_new - 1]
    if early and progress:
        step = max(1, len(early) // progress)
        picks += [(i, "progress") for i in early[::step][:progress]]
    out: list[FailurePoint] = []
    taken: set[int] = set()
    for i, reason in picks:
        if i in taken or (len(out) >= limit and reason != "progress"):
            continue
        taken.add(i)
        out.append(_point(rec, i, log[i], reason))
    return out


def _point(rec: EpisodeRecord, i: int, s: dict, reason: str) -> FailurePoint:
    """The point of step ``i`` of ``rec``'s log (``s``, an entry with its state)."""
    st = s["state"]
    return FailurePoint(
        rec.episode_id, rec.family or "", int(s.get("step", i)), reason, str(s.get("status", "action")), s.get("rule"), s.get("action"),
        tuple(tuple(f) for f in st.get("facts", [])), tuple(tuple(f) for f in st.get("prev", [])),
    )


def _by_family(records: list[EpisodeRecord], limit: int | None = None) -> list[EpisodeRecord]:
    """``records`` taken round-robin over their families (sorted), each family in bank order;
    at most ``limit``."""
    by_fam: dict[str, list[EpisodeRecord]] = {}
    for r in records:
        by_fam.setdefault(r.family or "", []).append(r)
    chosen: list[EpisodeRecord] = []
    while (limit is None or len(chosen) < limit) and any(by_fam.values()):
        for fam in sorted(by_fam):
            if by_fam[fam] and (limit is None or len(chosen) < limit):
                chosen.append(by_fam[fam].pop(0))
    return chosen


def failure_points(records: list[EpisodeRecord], *, max_episodes: int = MAX_EPISODES) -> list[FailurePoint]:
    """Points of up to ``max_episodes`` failed episodes, sampled across families in bank order."""
    out: list[FailurePoint] = []
    for r in _by_family([r for r in records if not r.success], max_episodes):
        out += episode_points(r)
    return out


def kept_points(records: list[EpisodeRecord], *, cap: int = MAX_KEPT) -> list[FailurePoint]:
    """Every kept state of the successful episodes, whole episodes taken round-robin over the
    families in bank order while they fit in ``cap`` (an episode longer than what is left is
    skipped; a shorter one later may still fit). Episodes without a kept log give none."""
    out: list[FailurePoint] = []
    for r in _by_family([r for r in records if r.success and r.kept_states]):
        if len(out) + len(r.steps_log) <= cap:
            out += [_point(r, i, s, "kept") for i, s in enumerate(r.steps_log)]
    return out


def write_points(path: str | Path, points: list[FailurePoint]) -> Path:
    path = Path(path)
    path.write_text("".join(json.dumps(p.to_json(), sort_keys=True) + "\n" for p in points), encoding="utf-8")
    return path


def read_points(text: str) -> list[FailurePoint]:
    return [FailurePoint.from_json(json.loads(l)) for l in text.splitlines() if l.strip()]
