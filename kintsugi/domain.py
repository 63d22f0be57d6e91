"""The contract between the engine and an environment adapter (layer S0).

An adapter supplies episodes of named banks, an environment that resets and
executes ground skill bindings, the S0 raw facts of every observation, and the
environment's own success signal. The engine never imports an adapter: domains
are found by name through :mod:`kintsugi.registry`.

Values crossing this boundary are plain Python ``int`` or ``str``. A ``str``
that is a clingo identifier (``[a-z_][A-Za-z0-9_']*``) becomes a constant, any
other ``str`` becomes a quoted string. Adapters should normalise object names
into identifiers (``"alarm clock 1"`` -> ``alarmclock_1``) so KB rules can
name them.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Protocol, runtime_checkable

Value = int | str
#: One S0 raw fact: predicate name followed by its arguments, e.g. ``("got", "oak_log", 1)``.
RawFact = tuple


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode of a bank: everything needed to reset an environment deterministically."""

    domain: str
    bank: str
    episode_id: str
    horizon: int
    family: str = ""
    seed: int | None = None
    #: adapter-specific, JSON-serialisable parameters (a game path, a goal item, ...)
    params: Mapping[str, Any] = field(default_factory=dict)


#: What a split is for. Tuning (verify/gate/evolve/repair focus or protect banks) is
#: allowed on ``train`` and ``dev`` splits; a ``heldout`` split is for reporting only.
SPLIT_KINDS = ("train", "dev", "heldout")


@dataclass(frozen=True)
class Split:
    """One data split of a domain: seed ranges or game folders, and what it may be used for."""

    name: str
    kind: str
    description: str = ""

    def __post_init__(self) -> None:
        if not self.name or not isinstance(self.name, str):
            raise ValueError("a split needs a name")
        if self.kind not in SPLIT_KINDS:
            raise ValueError(f"split {self.name!r}: kind must be one of {', '.join(SPLIT_KINDS)}, got {self.kind!r}")

    @property
    def heldout(self) -> bool:
        return self.kind == "heldout"


@dataclass(frozen=True)
class SeedSplits:
    """The train/held-out seed ranges of a domain whose episodes are (task, seed) pairs.

    Episode ``i`` of a task on split ``s`` uses seed ``base(s) + i``: train seeds are
    ``0 .. size-1``, held-out seeds ``size .. 2*size-1``, so the splits are disjoint for
    any ``episodes <= size``. MetaWorld and RoboSuite share it (through
    :class:`SeedSplitDomain`); ``--split`` picks the split, ``train`` is the default.
    """

    size: int = 10_000
    #: what one split covers, for the descriptions ``kintsugi domains`` prints
    unit: str = "every task"

    NAMES = ("train", "heldout")
    DEFAULT = "train"

    def __post_init__(self) -> None:
        if not isinstance(self.size, int) or isinstance(self.size, bool) or self.size < 1:
            raise ValueError(f"a seed split needs a positive size, got {self.size!r}")

    @property
    def bases(self) -> dict[str, int]:
        """The first seed of each split by name."""
        return {"train": 0, "heldout": self.size}

    def splits(self, notes: Mapping[str, str] | None = None) -> dict[str, Split]:
        """The two :class:`Split` s; ``notes`` adds a domain's remark to a split's description."""
        notes = notes or {}
        text = {
            "train": f"seeds 0..{self.size - 1} of {self.unit} (--split train, the default)",
            "heldout": f"seeds {self.size}..{2 * self.size - 1} of {self.unit} (--split heldout)",
        }
        return {n: Split(n, n, text[n] + (f"; {notes[n]}" if notes.get(n) else "")) for n in self.NAMES}

    def check(self, split: str | None) -> str:
        """The split ``options.split`` names (``None`` -> ``train``). Raises :class:`DomainError`."""
        from .errors import DomainError

        split = split or self.DEFAULT
        if split not in self.NAMES:
            raise DomainError(f"unknown split {split!r} (splits: {', '.join(self.NAMES)})")
        return split

    def seed(self, split: str, index: int) -> int:
        """The seed of episode ``index`` (0-based) of a task on ``split``."""
        return self.bases[self.check(split)] + index

    def seeds(self, split: str | None, episodes: int | None, default: int) -> tuple[str, list[int]]:
        """The checked split and the seeds of ``episodes`` episodes per task on it (``None`` -> ``default``)."""
        from .errors import DomainError

        split = self.check(split)
        n = default if episodes is None else int(episodes)
        if not 1 <= n <= self.size:
            raise DomainError(f"episodes per task must be in 1..{self.size}, got {n}")
        return split, [self.bases[split] + i for i in range(n)]

    def split_of_seed(self, seed: int) -> str:
        """The split a single seed belongs to: seeds from ``size`` up are held out.

        Seeds past the held-out range are no bank's data, but they count as held out
        so that tuning on single seeds can never reach the held-out range unnoticed.
        """
        return "train" if 0 <= seed < self.size else "heldout"


@dataclass(frozen=True)
class BankOptions:
    """Typed options of a bank, the same for every command and the verifier.

    ``split`` picks a seed split for domains that have them (``train`` | ``heldout``),
    ``episodes`` is the number of episodes per task (or per seed), ``limit`` keeps only
    the first N episodes of the bank, ``s0`` picks an S0 contract for domains that have
    several. A domain ignores options it does not have, so ``None`` means "the default".
    """

    split: str | None = None
    episodes: int | None = None
    limit: int | None = None
    s0: str | None = None

    def __post_init__(self) -> None:
        for name in ("episodes", "limit"):
            v = getattr(self, name)
            if v is not None and (not isinstance(v, int) or isinstance(v, bool) or v < 1):
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        for name in ("split", "s0"):
            v = getattr(self, name)
            if v is not None and (not isinstance(v, str) or not v):
                raise ValueError(f"{name} must be a non-empty string, got {v!r}")

    def domain_kwargs(self) -> dict[str, Any]:
        """The options a domain's :meth:`Domain.episodes` receives (``limit`` is applied after)."""
        return {k: v for k, v in (("split", self.split), ("episodes", self.episodes), ("s0", self.s0)) if v is not None}


@dataclass(frozen=True)
class Observation:
    """What the policy may see after a reset or a step."""

    facts: tuple[RawFact, ...]
    #: the raw observation text, for logs and traces only (the KB sees ``facts``)
    text: str = ""


@dataclass(frozen=True)
class PrimitiveCall:
    """One call of an adapter primitive (declared ``primitive`` in the KB's S0)."""

    name: str
    args: tuple[Value, ...]

    def render(self) -> str:
        return f"{self.name}({', '.join(repr(a) for a in self.args)})"


@dataclass(frozen=True)
class StepResult:
    observation: Observation
    reward: float
    done: bool
    #: the environment's own success signal (never the KB's opinion of itself)
    success: bool
    #: True when the environment rejected the action (invalid / inadmissible command)
    invalid: bool = False
    feedback: str = ""


@runtime_checkable
class Env(Protocol):
    def reset(self) -> Observation: ...

    def execute(self, calls: tuple[PrimitiveCall, ...]) -> StepResult: ...

    def close(self) -> None: ...


class Domain(abc.ABC):
    """An environment adapter found by name through the registry."""

    #: registry name, e.g. ``"textcraft"``
    name: str = ""

    @abc.abstractmethod
    def banks(self) -> Mapping[str, str]:
        """Bank names (or name patterns such as ``seed:A-B``) with a one-line description."""

    @abc.abstractmethod
    def episodes(self, bank: str, **options: Any) -> list[EpisodeSpec]:
        """The episodes of ``bank`` in a fixed order. Raises :class:`kintsugi.errors.DomainError`."""

    @abc.abstractmethod
    def make_env(self, spec: EpisodeSpec) -> Env:
        """A fresh environment for one episode."""

    def default_kb(self) -> str | None:
        """Path of the KB this domain runs by default, or None."""
        return None

    def splits(self) -> Mapping[str, Split]:
        """The domain's data splits by name. The default declares one ``dev`` split and no held-out data."""
        return {"dev": Split("dev", "dev", "every bank of this domain (no held-out data declared)")}

    def split_of(self, bank: str, options: BankOptions = BankOptions()) -> str:
        """The name of the split the episodes of ``bank`` (with ``options``) come from.

        A bank that mixes splits belongs to the most restricted one it touches (held-out
        wins), so the held-out guard cannot be side-stepped with a wider bank.
        """
        return options.split or next(iter(self.splits()))

    def is_heldout(self, bank: str, options: BankOptions = BankOptions()) -> bool:
        name = self.split_of(bank, options)
        split = self.splits().get(name)
        return bool(split and split.heldout)

    def specs(self, bank: str, options: BankOptions = BankOptions()) -> list[EpisodeSpec]:
        """The episodes of ``bank`` under typed ``options``: what every command and the verifier call."""
        specs = self.episodes(bank, **options.domain_kwargs())
        return specs[: options.limit] if options.limit else specs

    def describe(self, spec: EpisodeSpec) -> dict[str, Any]:
        """A JSON-serialisable description of one episode, printed by ``kintsugi episodes``.

        The default is the spec's own fields; a domain overrides it to show what the
        episode starts from (the Predicators domains print the initial objects with their
        features, the goal atoms and the initial atoms, in their fixtures' format)."""
        return {
            "episode_id": spec.episode_id,
            "domain": spec.domain,
            "bank": spec.bank,
            "family": spec.family,
            "seed": spec.seed,
            "horizon": spec.horizon,
            "params": dict(spec.params),
        }

    def baselines(self) -> Mapping[str, Any]:
        """Named peer baselines run beside the KB policy.

        Each value is a picklable callable ``(spec) -> dict`` that plays one episode and returns
        at least ``episode_id``, ``family``, ``success`` (the environment's own signal), ``steps``
        and ``wall_s``: the keys :func:`kintsugi.runner.summarize` reads. A baseline module never
        imports its domain module; the domain passes what it needs (e.g. ``make_env``) with
        :func:`functools.partial`.
        """
        return {}


class SeedSplitDomain(Domain):
    """A :class:`Domain` with the shared train/held-out seed splits of :class:`SeedSplits`.

    A subclass sets ``seed_splits`` and builds its episodes from ``seed_splits.seeds(...)``;
    :meth:`splits` and :meth:`split_of` (which checks ``options.split``) come from here.
    """

    seed_splits: SeedSplits = SeedSplits()

    def splits(self) -> Mapping[str, Split]:
        return self.seed_splits.splits()

    def split_of(self, bank: str, options: BankOptions = BankOptions()) -> str:
        return self.seed_splits.check(options.split)


def repo_kb(*parts: str) -> str | None:
    """A KB shipped in the repository's ``kb/`` folder, e.g. ``repo_kb("metaworld", "metaworld.kb")``.

    Looked up beside the installed package (editable installs and source checkouts) and then
    under the current directory; None when neither has it. Every domain's ``default_kb`` uses
    this, so a KB is found the same way for all of them.
    """
    from pathlib import Path

    for base in (Path(__file__).resolve().parents[1], Path.cwd()):
        p = base.joinpath("kb", *parts)
        if p.is_file():
            return str(p)
    return None


def normalize_name(text: str) -> str:
    """Turn an object name from observation text into a clingo identifier."""
    out = []
    for ch in text.strip().lower():
        if ch.isalnum():
            out.append(ch)
        elif out and out[-1] != "_":
            out.append("_")
    name = "".join(out).strip("_") or "x"
    if not name[0].isalpha():
        name = "n_" + name
    return name


def as_raw_facts(items: Iterable[tuple]) -> tuple[RawFact, ...]:
    """Deduplicate and sort raw facts so the same observation always yields the same tuple."""
    return tuple(sorted(set(tuple(i) for i in items), key=lambda f: tuple((type(v).__name__, v) for v in f)))
