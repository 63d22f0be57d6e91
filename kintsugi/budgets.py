"""Budgets: every decision gets a grounding budget, every episode a wall budget.

clingo's grounder is C++ and does not return to Python while it grounds, so a signal
handler cannot stop it. The grounding guard works with the operating system instead:

* memory: around each decision the process's data limit (``RLIMIT_DATA``) is set to its
  current size plus ``grounding_mb``; when the grounder needs more, its allocation fails
  and clingo raises ``MemoryError``, which becomes a :class:`BudgetError`;
* wall time: a watchdog thread (clingo releases the GIL while it grounds) squeezes that
  limit down to the current size once ``grounding_s`` has passed, so the grounder's next
  allocation fails the same way. A grounder that runs away keeps allocating, so this
  returns within a fraction of a second of the deadline.

The episode wall budget is checked between steps by :func:`kintsugi.runner.run_episode`;
worker processes that do not come back (a simulator that hangs inside one step) are
killed by their backend shortly after the budget and recorded as errored.
"""

from __future__ import annotations

import _thread
import ctypes
import os
import resource
import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, TypeVar

from . import ir
from .errors import BudgetError

if TYPE_CHECKING:  # pragma: no cover
    from .engine import Engine

T = TypeVar("T")
_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096


@dataclass(frozen=True)
class Budgets:
    """Per-decision grounding budget (wall seconds, extra memory in MB) and per-episode wall budget.

    ``None`` switches a budget off."""

    grounding_s: float | None = 5.0
    grounding_mb: int | None = 1024
    episode_s: float | None = 900.0
    #: extra seconds a backend waits past the episode budget before it kills the worker
    kill_grace_s: float = 10.0

    def __post_init__(self) -> None:
        if isinstance(self.kill_grace_s, bool) or not isinstance(self.kill_grace_s, (int, float)) or self.kill_grace_s < 0:
            raise ValueError(f"kill_grace_s must be a non-negative number, got {self.kill_grace_s!r}")
        for name in ("grounding_s", "grounding_mb", "episode_s"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or v <= 0):
                raise ValueError(f"budget {name} must be a positive number or None, got {v!r}")

    def kill_after(self) -> float | None:
        """Seconds after which a backend kills a worker whose episode has not come back."""
        return None if self.episode_s is None else self.episode_s * 1.1 + self.kill_grace_s


DEFAULT_BUDGETS = Budgets()
UNLIMITED = Budgets(None, None, None)


# ------------------------------------------------------------------ memory limit


def statm_bytes(field: int) -> int:
    """Field ``field`` of /proc/self/statm in bytes (1: resident, 5: data plus stack)."""
    with open("/proc/self/statm", "rb") as f:
        return int(f.read().split()[field]) * _PAGE


def _data_bytes() -> int:
    """The process's data size as the kernel counts it for RLIMIT_DATA (plus its stack)."""
    return statm_bytes(5)


#: how long a reading of the data size serves the caps of later decisions (seconds): reading
#: /proc/self/statm costs more than a cached decision. A cap set from a reading this old is
#: short by what the process allocated since (small beside ``grounding_mb``)
DATA_READING_S = 0.25
_reading: list = [-1.0, 0]  # [monotonic time of the reading, bytes]


def _data_bytes_recent() -> int:
    now = time.monotonic()
    if now - _reading[0] > DATA_READING_S:
        _reading[1] = _data_bytes()
        _reading[0] = now
    return _reading[1]


_CAN_LIMIT = os.path.exists("/proc/self/statm") and hasattr(resource, "RLIMIT_DATA")


class _Timeout(BaseException):
    """Raised inside the guarded thread when its deadline passes (BaseException: no
    ``except Exception`` in engine code swallows it)."""


def _inject(tid: int, exc: type[BaseException] | None) -> None:
    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(tid), ctypes.py_object(exc) if exc is not None else None)


class _Watchdog:
    """One thread per process. When a guarded decision runs past its deadline it squeezes
    the data limit (stops a grounder inside clingo) and raises :class:`_Timeout` in the
    guarded thread (stops an evaluation in Python)."""

    def __init__(self) -> None:
        self._cv = threading.Condition()
        self._deadline: float | None = None
        self._token = 0
        self._tid = 0
        self.fired = -1
        self._idle = False
        self._running = False

    def arm(self, seconds: float) -> int:
        with self._cv:
            if not self._running:
                # the low-level start does not wait for the thread to signal that it runs
                # (threading.Thread.start does, and a thread that cannot start in a forked
                # child left that wait hanging); without a watchdog only the memory cap applies
                self._running = True
                try:
                    _thread.start_new_thread(self._run_quietly, ())
                except RuntimeError:
                    self._running = False
            self._token += 1
            self._tid = threading.get_ident()
            self._deadline = time.monotonic() + seconds
            if self._idle:  # a thread waiting on an earlier deadline wakes then and waits on
                self._cv.notify()
            return self._token

    def disarm(self, token: int) -> bool:
        """Stop watching and withdraw a pending timeout; True when the deadline fired for this token."""
        with self._cv:
            if self._token == token:
                self._deadline = None
            fired = self.fired == token
            if fired:
                _inject(self._tid, None)
            return fired

    def _run_quietly(self) -> None:
        try:
            self._run()
        except BaseException:  # pragma: no cover - a dying watchdog must not take the process with it
            pass
        finally:
            self._running = False

    def _run(self) -> None:
        with self._cv:
            while True:
                if self._deadline is None:
                    self._idle = True
                    self._cv.wait()
                    self._idle = False
                    continue
                remaining = self._deadline - time.monotonic()
                if remaining > 0:
                    self._cv.wait(remaining)
                    continue
                self._deadline = None
                self.fired = self._token
                try:
                    _soft, hard = resource.getrlimit(resource.RLIMIT_DATA)
                    now = _data_bytes()
                    resource.setrlimit(resource.RLIMIT_DATA, (now if hard == resource.RLIM_INFINITY else min(now, hard), hard))
                except (OSError, ValueError):  # pragma: no cover - nothing to squeeze with
                    pass
                _inject(self._tid, _Timeout)


_DOG = _Watchdog()


def _reset_after_fork() -> None:
    global _DOG, _OWNER, _OWNER_LOCK
    _DOG = _Watchdog()
    _OWNER = None
    _OWNER_LOCK = threading.Lock()  # a lock held by a parent's thread at the fork would stay held
    _reading[0] = -1.0


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_reset_after_fork)


def call_guarded(engine: "Engine", budgets: Budgets | None, fn: Callable[[], T], what: str = "decision") -> T:
    """``fn()`` (one decision of ``engine``) under ``budgets``; a blown budget raises BudgetError.

    After a BudgetError the engine may hold half-built caches: build a fresh one. The data
    limit is per process, so one decision at a time is guarded: a decision that another
    thread starts meanwhile runs unguarded."""
    if budgets is None or (budgets.grounding_s is None and budgets.grounding_mb is None) or not _CAN_LIMIT:
        return fn()
    global _OWNER
    me = threading.get_ident()
    # the guard is a thread ident, taken under a lock held for the check-and-take only: two
    # threads cannot both take it, and a timeout delivered while guarded cannot leave it
    # taken for good. The same thread may re-enter; only the call that took it gives it back.
    with _OWNER_LOCK:
        took = _OWNER is None
        if took:
            _OWNER = me
    if not took and _OWNER != me:
        return fn()
    try:
        return _guarded(engine, budgets, fn, what)
    finally:
        if took:
            _OWNER = None


#: the thread whose decision is guarded now (the data limit is per process: one at a time)
_OWNER: int | None = None
_OWNER_LOCK = threading.Lock()


def _guarded(engine: "Engine", budgets: Budgets, fn: Callable[[], T], what: str) -> T:
    soft, hard = resource.getrlimit(resource.RLIMIT_DATA)
    if budgets.grounding_mb is not None:
        cap = _data_bytes_recent() + int(budgets.grounding_mb) * 2**20
        if hard != resource.RLIM_INFINITY:
            cap = min(cap, hard)
        if soft == resource.RLIM_INFINITY or cap < soft:
            resource.setrlimit(resource.RLIMIT_DATA, (cap, hard))
    t0 = time.monotonic()
    token: int | None = None
    outcome, result, error = "ok", None, None
    # every way out of fn() (a result, a budget, any other exception) passes through the
    # withdrawal and the restore below: an error that skipped them would leave the watchdog
    # armed (a stray timeout later, anywhere in the thread) and the data limit lowered for good
    try:
        try:
            if budgets.grounding_s is not None:
                token = _DOG.arm(budgets.grounding_s)
            result = fn()
        except MemoryError:
            outcome = "memory"
        except RuntimeError as e:
            outcome, error = ("memory", None) if "bad_alloc" in str(e) else ("error", e)
        except _Timeout:
            outcome = "timeout"
        except BaseException as e:  # passed on unchanged once the guard is down
            outcome, error = "error", e
    except _Timeout:  # a timeout landing inside one of the handlers above
        outcome = "timeout" if outcome == "ok" else outcome
    # withdraw the watchdog; a timeout delivered while doing so is the same timeout
    fired = False
    while token is not None:
        try:
            fired = _DOG.disarm(token)
            break
        except _Timeout:
            outcome = "timeout" if outcome == "ok" else outcome
    while True:  # the limit must come back even if a late timeout lands here
        try:
            resource.setrlimit(resource.RLIMIT_DATA, (soft, hard))
            break
        except _Timeout:
            outcome = "timeout" if outcome == "ok" else outcome
    if outcome == "ok":
        return result  # type: ignore[return-value]
    if outcome == "error":
        raise error  # type: ignore[misc]
    elapsed = time.monotonic() - t0
    suspects = growth_suspects(engine)
    if fired:
        budget, head = "grounding_wall", f"grounding budget exceeded: the {what} took more than {budgets.grounding_s:g} s (--grounding-budget)"
    else:
        budget, head = "grounding_memory", f"grounding budget exceeded: the {what} needed more than {budgets.grounding_mb} MB (--grounding-mb) after {elapsed:.1f} s"
    if suspects:
        tail = "; entries that can grow without bound: " + ", ".join(f"{k} ({why})" for k, why in suspects)
    else:
        tail = "; no recursive entry grows new terms, so the state or the KB's joins are too large for the budget"
    raise BudgetError(head + tail, budget=budget, entries=tuple(k for k, _ in suspects))


def growth_suspects(engine: "Engine") -> list[tuple[str, str]]:
    """Entries whose recursion can build new terms: the checker's unbounded-recursion
    findings first, then every other entry with recursive clauses."""
    out: dict[str, str] = {}
    for w in engine.checked.warnings:
        if w.code == "unbounded-recursion" and w.key:
            out.setdefault(w.key, w.message.split(":")[0])
    deps: dict[str, set[str]] = {}
    key_of: dict[str, str] = {}
    for c in engine.program.clauses:
        preds = {l.atom.pred for l in c.body if isinstance(l, ir.AtomLit) and not getattr(l, "prev", False)}
        deps.setdefault(c.head.pred, set()).update(preds)
        key_of.setdefault(c.head.pred, c.key)
    for pred in sorted(deps):
        if pred.startswith("k_"):
            continue
        seen, stack = set(), list(deps[pred])
        while stack:
            q = stack.pop()
            if q == pred:
                out.setdefault(key_of[pred], "recursive")
                break
            if q not in seen:
                seen.add(q)
                stack.extend(deps.get(q, ()))
    return sorted(out.items())
