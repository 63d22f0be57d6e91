"""Where episodes run: a local process pool, or Ray (a local instance or a cluster).

Both backends hand every episode of a bank to a worker that holds the domain and a
compiled KB, and both give back the same per-episode records in bank order. The
worker code is the same (:class:`EpisodeWorker`); only dispatch differs.

Faults: a worker that dies mid-episode (killed, out of memory, a simulator that
segfaults) is replaced and its episode is retried once (``retries``), then recorded as
errored (``error_kind == "crashed"``). A worker whose episode has not come back well
after the episode wall budget is killed and the episode recorded as ``budget``. A worker
whose resident memory has passed ``recycle_mb`` after an episode is replaced (this bounds
clingo's memory; ``recycle`` also replaces workers every so many episodes).

Both arms of ``kintsugi run --baseline`` go through the same local pool (:func:`run_specs`
for the KB policy, :func:`run_baseline_specs` for a peer baseline): the same scheduling,
the same recycling, the same heap housekeeping and the same CPU clock. Before it forks
its workers, the pool calls the domain's ``preload()`` when it has one (MetaWorld imports
its simulator package there), so the workers of both arms inherit those imports instead
of each importing them again inside its first episode.

Ray: ``--backend ray`` starts a local Ray instance with ``--workers`` CPUs, or joins a
cluster given by ``--ray-address`` / ``RAY_ADDRESS``. Episodes go to actors (one CPU
each) that keep an environment adapter and a compiled KB between episodes.
"""

from __future__ import annotations

import functools
import os
import signal
import sys
import time
from collections import deque
from dataclasses import asdict, dataclass, field
from typing import Any, Callable

from .budgets import DEFAULT_BUDGETS, Budgets
from .domain import EpisodeSpec
from .episode import EpisodeRecord, _resident, run_episode, settle_heap
from .errors import DomainError, KintsugiError

BACKENDS = ("local", "ray")
#: environment variables a Ray cluster's workers get from the driver
FORWARDED_ENV = ("KINTSUGI_SHARED_DATA", "MUJOCO_GL", "LITELLM_LOCAL_MODEL_COST_MAP", "PYTHONHASHSEED")


@dataclass(frozen=True)
class BackendConfig:
    """How a bank is run: backend, worker count, Ray address, budgets, recycling and retries."""

    name: str = "local"
    workers: int = 1
    ray_address: str | None = None
    budgets: Budgets = DEFAULT_BUDGETS
    #: episodes a worker runs before it is replaced (None: no limit by count)
    recycle: int | None = None
    #: resident MB after an episode at which a worker is replaced (bounds clingo's memory; None: no limit)
    recycle_mb: int | None = 2048
    #: times an episode whose worker died is run again before it is recorded as errored
    retries: int = 1

    def __post_init__(self) -> None:
        if self.name not in BACKENDS:
            raise KintsugiError(f"unknown backend {self.name!r} (known: {', '.join(BACKENDS)})")
        if not isinstance(self.workers, int) or self.workers < 1:
            raise KintsugiError(f"--workers must be at least 1, got {self.workers!r}")
        if (self.recycle is not None and self.recycle < 1) or (self.recycle_mb is not None and self.recycle_mb < 1) or self.retries < 0:
            raise KintsugiError("recycle and recycle_mb must be >= 1 (or None) and retries >= 0")
        if self.ray_address is not None and self.name != "ray":
            raise KintsugiError("--ray-address needs --backend ray")

    @classmethod
    def from_args(cls, args: Any) -> "BackendConfig":
        """From the options added by :func:`add_backend_args` (and ``--workers``)."""

        def opt(name, default):
            v = getattr(args, name, None)
            return default if v is None else (None if v == 0 else v)

        budgets = Budgets(
            grounding_s=opt("grounding_budget", DEFAULT_BUDGETS.grounding_s),
            grounding_mb=opt("grounding_mb", DEFAULT_BUDGETS.grounding_mb),
            episode_s=opt("episode_budget", DEFAULT_BUDGETS.episode_s),
        )
        name = getattr(args, "backend", None) or "local"
        address = getattr(args, "ray_address", None)
        if name == "ray" and address is None:
            address = os.environ.get("RAY_ADDRESS") or None
        return cls(name=name, workers=max(1, int(getattr(args, "workers", 1) or 1)), ray_address=address, budgets=budgets)


def add_backend_args(parser) -> None:
    """``--backend``, ``--ray-address`` and the budget options, for every command that runs banks.

    Commands add ``--workers`` themselves; read everything back with :meth:`BackendConfig.from_args`."""
    g = parser.add_argument_group("backend and budgets")
    g.add_argument("--backend", choices=BACKENDS, default="local", help="run episodes in a local process pool or on Ray (default: local)")
    g.add_argument("--ray-address", help="join this Ray cluster (default: $RAY_ADDRESS, else start a local Ray instance)")
    g.add_argument("--grounding-budget", type=float, metavar="S", help=f"wall seconds one decision may ground (default {DEFAULT_BUDGETS.grounding_s:g}; 0: off)")
    g.add_argument("--grounding-mb", type=int, metavar="MB", help=f"memory one decision may add (default {DEFAULT_BUDGETS.grounding_mb}; 0: off)")
    g.add_argument("--episode-budget", type=float, metavar="S", help=f"wall seconds one episode may take (default {DEFAULT_BUDGETS.episode_s:g}; 0: off)")


@dataclass
class RunStats:
    """What a backend reports about one bank: time outside episodes is its overhead."""

    backend: str
    workers: int
    episodes: int = 0
    startup_s: float = 0.0
    wall_s: float = 0.0
    #: sum of the episodes' own wall times
    episode_s: float = 0.0
    #: CPU seconds (user + system) the workers spent inside episodes, whatever the machine's load
    cpu_s: float = 0.0
    retried: int = 0
    crashed: int = 0
    killed: int = 0
    worker_pids: list[int] = field(default_factory=list)

    def as_dict(self) -> dict:
        d = asdict(self)
        d.pop("worker_pids")
        busy = self.episode_s / max(1, min(self.workers, max(1, self.episodes)))
        d["overhead_s"] = round(max(0.0, self.wall_s - busy), 3)
        d["overhead_share"] = round(d["overhead_s"] / self.wall_s, 4) if self.wall_s else None
        steady = self.wall_s - self.startup_s
        #: episodes in flight on average once the workers are up (the workers' occupancy)
        d["parallelism"] = round(self.episode_s / steady, 3) if steady > 0 else None
        for k in ("startup_s", "wall_s", "episode_s", "cpu_s"):
            d[k] = round(d[k], 3)
        return d


# ------------------------------------------------------------------ the worker (both backends)


class EpisodeWorker:
    """Holds a domain and a compiled KB; runs episodes one at a time."""

    def __init__(self, domain_name: str, kb_path: str, kb_text: str | None, budgets: Budgets, episode_kw: dict | None = None, engine=None):
        from .registry import get_domain

        self.domain = get_domain(domain_name)
        self.kb_path, self.kb_text = kb_path, kb_text
        self.budgets = budgets
        #: further keyword arguments of run_episode (save_states, save_traces, ...)
        self.episode_kw = dict(episode_kw or {})
        if engine is None:  # not inherited from a forking parent (a Ray actor, a spawned worker): the same start
            _preload(domain_name)
            engine = self._build()
            if engine.fast is not None:
                engine.fast.prepare()
        self.engine = engine

    def _build(self):
        from .engine import Engine
        from .syntax import kb_from_text

        if os.path.exists(self.kb_path) or self.kb_text is None:
            return Engine.from_file(self.kb_path)
        return Engine(kb_from_text(self.kb_text, self.kb_path))

    def pid(self) -> int:
        return os.getpid()

    def run(self, spec: EpisodeSpec):
        rec = run_episode(self.engine, self.domain, spec, budgets=self.budgets, **self.episode_kw)
        if rec.error_kind == "budget":
            self.engine = self._build()  # a decision cut short may leave half-built caches
        return rec

    def run_timed(self, spec: EpisodeSpec):
        """(record, CPU seconds this process spent on it, its resident bytes afterwards)."""
        t = time.process_time()
        rec = self.run(spec)
        return rec, time.process_time() - t, _resident()


class BaselineWorker:
    """Holds a domain; runs episodes of one of its peer baselines (``Domain.baselines()``),
    one at a time, with the heap housekeeping of :func:`kintsugi.episode.run_episode`."""

    def __init__(self, domain_name: str, name: str):
        from .registry import get_domain

        self.domain = get_domain(domain_name)
        self.fn = self.domain.baselines()[name]

    def pid(self) -> int:
        return os.getpid()

    def run_timed(self, spec: EpisodeSpec):
        """(record dict with ``wall_s`` and ``cpu_s``, CPU seconds, resident bytes afterwards)."""
        w, t = time.perf_counter(), time.process_time()
        settle_heap()  # what run_episode does first, inside the episode's clocks there too
        settled = time.perf_counter() - w
        rec = dict(self.fn(spec))
        cpu = time.process_time() - t
        rec["wall_s"] = float(rec.get("wall_s", time.perf_counter() - w)) + settled
        rec.setdefault("cpu_s", round(cpu, 4))
        return rec, cpu, _resident()


def crashed_record(spec: EpisodeSpec, how: str, attempts: int):
    return EpisodeRecord(
        spec.episode_id, spec.family, False, 0,
        error=f"WorkerCrashed: the worker running this episode died ({how}) on each of {attempts} attempt(s)", error_kind="crashed",
    )


def killed_record(spec: EpisodeSpec, budgets: Budgets):
    return EpisodeRecord(
        spec.episode_id, spec.family, False, 0,
        error=f"BudgetError: episode wall budget exceeded: the episode did not come back within {budgets.kill_after():.0f} s "
        f"(--episode-budget {budgets.episode_s:g}); its worker was killed",
        error_kind="budget",
    )


class _Scheduler:
    """Bookkeeping shared by both backends: queue, attempts, results in bank order."""

    def __init__(self, cfg: BackendConfig, specs: list[EpisodeSpec], on_record, on_start, stats: RunStats, dicts: bool = False):
        self.cfg, self.specs, self.stats = cfg, specs, stats
        #: records are dicts (a baseline's), so the records of crashed or killed episodes are too
        self.dicts = dicts
        self.queue = deque(range(len(specs)))
        self.attempts = [0] * len(specs)
        self.results: list[Any] = [None] * len(specs)
        self.left = len(specs)
        self.on_record, self.on_start = on_record, on_start

    def take(self, last: str | None = None, others: frozenset = frozenset()) -> int | None:
        """The next episode for a worker whose last episode was of family ``last``: the next
        one of that family, else the next of a family no other worker is on (``others``),
        else the next. A worker that stays on one family pays its per-process set-up once
        (MetaWorld builds a task's model once per process); the records do not depend on
        which worker ran an episode."""
        if not self.queue:
            return None
        for want in ((lambda f: f == last) if last is not None else None, (lambda f: f not in others) if others else None):
            if want is None:
                continue
            for n, idx in enumerate(self.queue):
                if want(self.specs[idx].family):
                    del self.queue[n]
                    return idx
        return self.queue.popleft()

    def started(self, idx: int, pid: int) -> None:
        self.attempts[idx] += 1
        if self.on_start:
            self.on_start(self.specs[idx], pid)

    def done(self, idx: int, rec, cpu_s: float = 0.0, resident: int = 0) -> None:
        if self.dicts and isinstance(rec, EpisodeRecord):
            rec = rec.summary_dict()
        self.stats.cpu_s += cpu_s
        self.results[idx] = rec
        self.left -= 1
        self.stats.episode_s += float(rec["wall_s"] or 0.0) if isinstance(rec, dict) else rec.wall_s
        if self.on_record:
            self.on_record(rec)

    def died(self, idx: int, how: str) -> None:
        if self.attempts[idx] <= self.cfg.retries:
            self.stats.retried += 1
            self.queue.appendleft(idx)
        else:
            self.stats.crashed += 1
            self.done(idx, crashed_record(self.specs[idx], how, self.attempts[idx]))

    def recycle(self, count: int, resident: int) -> bool:
        """Whether a worker that has run ``count`` episodes and now holds ``resident`` bytes is
        replaced before its next episode (only while episodes are left to run)."""
        cfg = self.cfg
        due = (cfg.recycle is not None and count >= cfg.recycle) or (cfg.recycle_mb is not None and resident > cfg.recycle_mb * 2**20)
        return due and bool(self.queue)

    def timed_out(self, idx: int) -> None:
        self.stats.killed += 1
        self.done(idx, killed_record(self.specs[idx], self.cfg.budgets))


def run_specs(
    cfg: BackendConfig,
    domain_name: str,
    specs: list[EpisodeSpec],
    kb_path: str,
    *,
    episode_kw: dict | None = None,
    on_record: Callable | None = None,
    on_start: Callable[[EpisodeSpec, int], None] | None = None,
    stats: RunStats | None = None,
) -> list:
    """Run every episode on the configured backend; records come back in bank order.

    ``episode_kw`` are further keyword arguments of :func:`kintsugi.episode.run_episode`
    (``save_states``, ``save_traces``); ``on_record(rec)`` is called as each episode finishes (in completion order),
    ``on_start(spec, pid)`` when an episode is handed to the worker process ``pid``."""
    from .engine import Engine

    stats = stats if stats is not None else RunStats(cfg.name, cfg.workers)
    stats.backend, stats.workers, stats.episodes = cfg.name, cfg.workers, len(specs)
    t0 = time.perf_counter()
    engine = Engine.from_file(kb_path)  # a KB error is reported here, once, before any worker starts
    sched = _Scheduler(cfg, specs, on_record, on_start, stats)
    if specs:
        if cfg.name == "ray":
            _run_ray(cfg, domain_name, kb_path, episode_kw, sched, t0)
        else:
            make = functools.partial(_kb_worker, domain_name, kb_path, cfg.budgets, episode_kw)
            _run_local(cfg, domain_name, make, sched, t0, preloaded=(kb_path, engine))
    stats.wall_s = time.perf_counter() - t0
    return sched.results


def run_baseline_specs(
    cfg: BackendConfig,
    domain_name: str,
    name: str,
    specs: list[EpisodeSpec],
    *,
    on_record: Callable | None = None,
    stats: RunStats | None = None,
) -> list[dict]:
    """Run every episode with the domain's peer baseline ``name`` on the local pool, as
    :func:`run_specs` runs the KB policy (same scheduling, recycling, housekeeping and CPU
    clock; a Ray configuration runs it on the local pool with as many workers). Records
    (dicts, with ``wall_s`` and ``cpu_s``) come back in bank order."""
    from .registry import get_domain

    if name not in get_domain(domain_name).baselines():
        raise DomainError(f"domain {domain_name} has no baseline {name!r}")
    stats = stats if stats is not None else RunStats("local", cfg.workers)
    stats.backend, stats.workers, stats.episodes = "local", cfg.workers, len(specs)
    t0 = time.perf_counter()
    sched = _Scheduler(cfg, specs, on_record, None, stats, dicts=True)
    if specs:
        _run_local(cfg, domain_name, functools.partial(BaselineWorker, domain_name, name), sched, t0)
    stats.wall_s = time.perf_counter() - t0
    return sched.results


# ------------------------------------------------------------------ local process pool

_PRELOADED: dict[str, Any] = {}
_PARENT_ENDS: set = set()  # the parent's ends of every worker pipe (a forked worker closes them)


def _die_with_parent() -> None:
    """Linux: the kernel SIGKILLs this worker when the process that started it dies."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # pragma: no cover
            pass


def _kb_worker(domain_name: str, kb_path: str, budgets: Budgets, episode_kw: dict | None) -> EpisodeWorker:
    worker = EpisodeWorker(domain_name, kb_path, None, budgets, episode_kw, engine=_PRELOADED.get(kb_path))
    _PRELOADED.clear()
    return worker


def _local_main(conn, make: Callable) -> None:
    _die_with_parent()
    for end in list(_PARENT_ENDS):  # else a dead parent's pipe never reads as closed here
        end.close()
    _PARENT_ENDS.clear()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles ^C and stops its workers
    worker = make()
    while True:
        try:
            spec = conn.recv()
        except (EOFError, OSError):
            return
        if spec is None:
            return
        conn.send(worker.run_timed(spec))


def _preload(domain_name: str) -> None:
    """The domain's ``preload()`` (imports its workers would each repeat), in the parent."""
    from .registry import get_domain

    fn = getattr(get_domain(domain_name), "preload", None)
    if callable(fn):
        try:
            fn()
        except DomainError:  # e.g. a package missing: each episode reports it
            pass


class _Proc:
    def __init__(self, ctx, make: Callable):
        self.conn, child = ctx.Pipe()
        _PARENT_ENDS.add(self.conn)
        self.proc = ctx.Process(target=_local_main, args=(child, make), daemon=True)
        self.proc.start()
        child.close()
        self.task: tuple[int, float] | None = None
        self.count = 0
        #: family of the last episode sent (a new process has none)
        self.family: str | None = None

    def stop(self, kill: bool = False) -> None:
        if kill and self.proc.is_alive():
            os.kill(self.proc.pid, signal.SIGKILL)
        else:
            try:
                self.conn.send(None)
            except (OSError, ValueError):
                pass
        self.proc.join(5)
        if self.proc.is_alive():
            os.kill(self.proc.pid, signal.SIGKILL)
            self.proc.join()
        _PARENT_ENDS.discard(self.conn)
        self.conn.close()

    def how(self) -> str:
        self.proc.join(5)
        code = self.proc.exitcode
        if code is not None and code < 0:
            try:
                return f"killed by signal {-code} ({signal.Signals(-code).name})"
            except ValueError:
                return f"killed by signal {-code}"
        return f"exit code {code}"


def _run_local(cfg, domain_name, make: Callable, sched: _Scheduler, t0, preloaded: tuple | None = None) -> None:
    """Run the scheduler's episodes on ``cfg.workers`` processes, each holding ``make()``
    (an :class:`EpisodeWorker` or a :class:`BaselineWorker`)."""
    import multiprocessing as mp
    from multiprocessing.connection import wait

    fork = sys.platform.startswith("linux")
    ctx = mp.get_context("fork" if fork else "spawn")
    if fork:
        _preload(domain_name)  # inherited by every worker, of either arm
        if preloaded is not None:  # children inherit the compiled KB (and its clause functions)
            _PRELOADED[preloaded[0]] = preloaded[1]
            if preloaded[1].fast is not None:
                preloaded[1].fast.prepare()
    procs: list[_Proc] = []
    try:
        procs = [_Proc(ctx, make) for _ in range(min(cfg.workers, sched.left))]
        sched.stats.worker_pids = [p.proc.pid for p in procs]
        sched.stats.startup_s = time.perf_counter() - t0
        kill_after = cfg.budgets.kill_after()
        while sched.left:
            for i, p in enumerate(procs):
                if p.task is None and sched.queue:
                    idx = sched.take(p.family, frozenset(q.family for q in procs if q is not p and q.family is not None))
                    p.conn.send(sched.specs[idx])
                    p.task = (idx, time.monotonic())
                    p.family = sched.specs[idx].family
                    sched.started(idx, p.proc.pid)
            busy = [p for p in procs if p.task is not None]
            if not busy:  # pragma: no cover - left > 0 means something is queued or running
                break
            timeout = 1.0
            if kill_after is not None:
                timeout = max(0.05, min(timeout, min(p.task[1] + kill_after for p in busy) - time.monotonic()))
            ready = set(wait([p.conn for p in busy] + [p.proc.sentinel for p in busy], timeout))
            for p in busy:
                idx = p.task[0]
                replace = False
                if p.conn in ready or p.proc.sentinel in ready:
                    try:
                        rec = p.conn.recv() if p.conn.poll() else None
                    except (EOFError, OSError):
                        rec = None
                    if rec is None:
                        sched.died(idx, p.how())
                        replace = True
                    else:
                        p.task = None
                        p.count += 1
                        sched.done(idx, *rec)
                        replace = sched.recycle(p.count, rec[2])
                elif kill_after is not None and time.monotonic() - p.task[1] > kill_after:
                    p.stop(kill=True)
                    sched.timed_out(idx)
                    p.task = None
                    replace = True
                if replace:
                    p.task = None
                    p.stop(kill=not p.proc.is_alive() or p.conn.closed)
                    n = procs.index(p)
                    procs[n] = _Proc(ctx, make)
                    sched.stats.worker_pids.append(procs[n].proc.pid)
    finally:
        if preloaded is not None:
            _PRELOADED.pop(preloaded[0], None)
        for p in procs:
            p.stop(kill=p.task is not None)


# ------------------------------------------------------------------ Ray


def ray_init(cfg: BackendConfig):
    """Import Ray and connect: the cluster at ``cfg.ray_address``, else a local instance."""
    try:
        import ray
    except ImportError:
        raise DomainError("the ray backend needs Ray: pip install -e '.[ray]'") from None
    if not ray.is_initialized():
        kw: dict[str, Any] = dict(include_dashboard=False, log_to_driver=False, logging_level="ERROR")
        try:
            if cfg.ray_address:  # a local instance's workers inherit this environment; a cluster's get these
                env = {k: os.environ[k] for k in FORWARDED_ENV if k in os.environ}
                ray.init(address=cfg.ray_address, runtime_env={"env_vars": env} if env else None, **kw)
            else:
                ray.init(num_cpus=cfg.workers, **kw)
        except (ConnectionError, RuntimeError, ValueError) as e:
            raise DomainError(f"cannot start or join Ray ({cfg.ray_address or 'local instance'}): {e}") from None
    return ray


def _run_ray(cfg, domain_name, kb_path, episode_kw, sched: _Scheduler, t0) -> None:
    from .syntax import format_kb, kb_from_modules, load_modules

    ray = ray_init(cfg)
    from ray.exceptions import GetTimeoutError, RayActorError, RayTaskError

    kb_text = format_kb(kb_from_modules(load_modules(kb_path)))  # for cluster nodes without the file
    Actor = ray.remote(num_cpus=1, max_restarts=0, max_task_retries=0)(EpisodeWorker)

    def new_actor():
        a = Actor.remote(domain_name, kb_path, kb_text, cfg.budgets, episode_kw)
        try:
            pid = ray.get(a.pid.remote(), timeout=600)
        except (RayActorError, RayTaskError, GetTimeoutError) as e:
            raise DomainError(f"a Ray worker could not start: {e}") from None
        sched.stats.worker_pids.append(pid)
        return {"actor": a, "pid": pid, "ref": None, "task": None, "count": 0, "family": None}

    slots: list[dict] = []
    try:
        slots = [new_actor() for _ in range(min(cfg.workers, sched.left))]
        sched.stats.startup_s = time.perf_counter() - t0
        kill_after = cfg.budgets.kill_after()
        while sched.left:
            for s in slots:
                if s["task"] is None and sched.queue:
                    idx = sched.take(s["family"], frozenset(o["family"] for o in slots if o is not s and o["family"] is not None))
                    s["ref"] = s["actor"].run_timed.remote(sched.specs[idx])
                    s["task"] = (idx, time.monotonic())
                    s["family"] = sched.specs[idx].family
                    sched.started(idx, s["pid"])
            busy = [s for s in slots if s["task"] is not None]
            if not busy:  # pragma: no cover
                break
            timeout = 1.0
            if kill_after is not None:
                timeout = max(0.05, min(timeout, min(s["task"][1] + kill_after for s in busy) - time.monotonic()))
            ready, _ = ray.wait([s["ref"] for s in busy], num_returns=1, timeout=timeout)
            ready_ids = {r.hex() for r in ready}
            for s in busy:
                idx = s["task"][0]
                replace = False
                if s["ref"].hex() in ready_ids:
                    try:
                        rec = ray.get(s["ref"])
                    except (RayActorError, RayTaskError):
                        sched.died(idx, "the Ray worker process died")
                        replace = True
                    else:
                        s["count"] += 1
                        sched.done(idx, *rec)
                        replace = sched.recycle(s["count"], rec[2])
                elif kill_after is not None and time.monotonic() - s["task"][1] > kill_after:
                    sched.timed_out(idx)
                    replace = True
                else:
                    continue
                s["task"] = s["ref"] = None
                if replace:
                    ray.kill(s["actor"], no_restart=True)
                    slots[slots.index(s)] = new_actor()
    finally:
        for s in slots:
            try:
                ray.kill(s["actor"], no_restart=True)
            except Exception:  # pragma: no cover - already gone
                pass
