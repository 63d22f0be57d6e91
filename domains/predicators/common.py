"""What the Predicators families (cover, blocks, painting, pybullet_cover) share.

An environment is re-implemented from its specification as an :class:`EnvModel`: its
object types, its predicates (plain Python functions of the state, used for the
environment's own success signal), its action space, a *pure* transition function
``transition(state, action) -> State`` and a task generator drawing from a NumPy
``Generator`` in upstream's order. A :class:`~.base.PredicatorsDomain` subclass (``base.py``) names the model
and gets banks, episodes, environments, fixture loading and fixture-format episode
descriptions for free.

Plugging an environment in
--------------------------

.. code-block:: python

    class PaintingModel(EnvModel):
        name = "painting"
        types = (ObjectType("obj", ("pose_x", ...)), ...)
        predicates = (Predicate("InBox", ("obj",), _in_box), ...)   # holds(state, args) -> bool
        goal_predicates = ("InBox", ...)
        action_space = ActionSpace(low=(...), high=(...))          # float32 bounds
        primitives = {"act": 8}                                    # KB primitive -> arity
        scale = 10**6                                              # S0 integer scale

        def generate_tasks(self, rng, num, split): ...             # -> list[Task]
        def transition(self, state, action): ...                   # -> State (raise EnvironmentFailure)
        def action_from_calls(self, calls, state): ...             # PrimitiveCalls -> float32 array
        # ... or declare primitive_actions = {"act": PrimitiveAction(slots, fixed)} and
        # primitives = primitive_arities(primitive_actions): action_from_calls is provided

    class PaintingDomain(PredicatorsDomain):
        name = "painting"
        model = PaintingModel()
        horizon = 100
        kb_path = ("predicators", "painting", "painting.kb")

    DOMAIN = PaintingDomain

The model goes in the family folder's ``env.py``, the domain class in ``domain.py`` and
``DOMAIN`` in ``__init__.py`` (the layout of every domain, ``domains/README.md``).

States are immutable and dtype-faithful: :meth:`State.get` returns a NumPy scalar of the
object's dtype (``float64`` or ``float32``), exactly as upstream's arrays would, so NumPy's
promotion rules apply as they do upstream; :meth:`State.set` casts the new values to the
object's dtype (a ``float32`` object stores ``float32(value)``). ``state.set(obj, feat=v)``
returns a new state.

Banks: ``test`` (seeds 0-9 x 50 test tasks, ``default_rng(S + 10000)``), ``seed:S`` and
``seed:A-B`` (those test tasks), ``train`` (upstream's 50 training tasks of seeds 0-9,
``default_rng(S)``), ``train:S``/``train:A-B``. Option ``episodes`` = tasks per seed
(default 50). Episode ids are ``<env>/<split>/seed<S>/<k>``; the family is ``seed<S>``
(``train-seed<S>``), so run summaries show a per-seed table.

S0: each observation is, for every object, ``obj(Name, Type)`` and
``feat(Name, Feature, V)`` with ``V = round(value * scale)`` (an integer), plus one
``goal_<snake predicate>(Args...)`` fact per goal atom (``Covers(b, t)`` ->
``goal_covers(b, t)``). Success is judged here, in Python: every goal atom holds.

Fixtures: ``../shared/data/predicators/<env>/seed<S>.json`` from the repository root, or
the folder named by ``$PREDICATORS_FIXTURES``. A missing fixture, a bad seed or a missing
optional dependency raises :class:`kintsugi.errors.DomainError` (exit code 5).
"""

from __future__ import annotations

import functools
import itertools
import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, ClassVar, Iterable, Mapping, Sequence

import numpy as np

from kintsugi.domain import PrimitiveCall
from kintsugi.errors import DomainError

FIXTURES_ENV = "PREDICATORS_FIXTURES"
TEST_SEED_OFFSET = 10000
NUM_TASKS = 50
TEST_SEEDS = tuple(range(10))
DTYPES = ("float64", "float32")
SPLITS = ("test", "train")


class EnvironmentFailure(Exception):
    """Upstream's ``EnvironmentFailure``: the action is impossible; the episode fails."""


# ----------------------------------------------------------------------------- fixtures


def fixtures_root() -> Path:
    """The fixtures folder: ``$PREDICATORS_FIXTURES``, else ``../shared/data/predicators``."""
    env = os.environ.get(FIXTURES_ENV)
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for base in (here.parents[2], Path.cwd()):
        p = base.parent / "shared" / "data" / "predicators"
        if p.is_dir():
            return p
    return here.parents[2].parent / "shared" / "data" / "predicators"


def fixture_path(env: str, seed: int) -> Path:
    return fixtures_root() / env / f"seed{seed}.json"


@functools.lru_cache(maxsize=16)
def load_fixture(env: str, seed: int) -> dict:
    """The golden fixture of ``env`` and ``seed`` (DomainError when missing or unreadable)."""
    path = fixture_path(env, seed)
    if not path.is_file():
        raise DomainError(f"no Predicators fixture {path} (set ${FIXTURES_ENV} to the fixtures folder)")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise DomainError(f"cannot read Predicators fixture {path}: {e}") from None


def fixture_seeds(env: str) -> list[int]:
    folder = fixtures_root() / env
    seeds = [int(m.group(1)) for p in folder.glob("seed*.json") if (m := re.fullmatch(r"seed(\d+)\.json", p.name))]
    return sorted(seeds)


def json_float(v: float) -> float | str:
    """A feature value as the fixtures write it (Python float, infinity as ``"inf"``)."""
    v = float(v)
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return v


def _read_float(v: Any) -> float:
    if isinstance(v, str):
        return float(v)
    return float(v)


# ----------------------------------------------------------------------------- state


@dataclass(frozen=True)
class ObjectType:
    name: str
    features: tuple[str, ...]

    def __post_init__(self) -> None:
        if not self.name or len(set(self.features)) != len(self.features):
            raise ValueError(f"bad object type {self.name!r} {self.features!r}")


def _cast(values: Iterable[float], dtype: str) -> tuple[float, ...]:
    if dtype not in DTYPES:
        raise ValueError(f"unsupported dtype {dtype!r} (use {' or '.join(DTYPES)})")
    arr = np.asarray(list(values), dtype=np.dtype(dtype))
    return tuple(float(x) for x in arr)


@dataclass(frozen=True)
class ObjectState:
    """One object: its name, type, numpy dtype and feature values (exact values of that dtype)."""

    name: str
    type: ObjectType
    dtype: str
    values: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.values) != len(self.type.features):
            raise ValueError(f"object {self.name}: {len(self.values)} values for features {self.type.features}")
        object.__setattr__(self, "values", _cast(self.values, self.dtype))

    def get(self, feature: str) -> np.floating:
        return np.dtype(self.dtype).type(self.values[self.index(feature)])

    def index(self, feature: str) -> int:
        try:
            return self.type.features.index(feature)
        except ValueError:
            raise KeyError(f"object {self.name} of type {self.type.name} has no feature {feature!r}") from None

    def array(self) -> np.ndarray:
        return np.array(self.values, dtype=np.dtype(self.dtype))

    def to_json(self) -> dict:
        return {"name": self.name, "type": self.type.name, "dtype": self.dtype, "features": {f: json_float(v) for f, v in zip(self.type.features, self.values)}}


@dataclass(frozen=True)
class State:
    """An object-centric state: objects in sorted-name order; ``extra`` holds e.g. ``simulator_state``."""

    objects: tuple[ObjectState, ...]
    extra: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        objs = tuple(sorted(self.objects, key=lambda o: o.name))
        names = [o.name for o in objs]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate object names in {names}")
        object.__setattr__(self, "objects", objs)
        object.__setattr__(self, "_index", {o.name: i for i, o in enumerate(objs)})

    # access
    def obj(self, name: str) -> ObjectState:
        i = self._index.get(name)  # type: ignore[attr-defined]
        if i is None:
            raise KeyError(f"no object {name!r} in the state")
        return self.objects[i]

    def __contains__(self, name: str) -> bool:
        return name in self._index  # type: ignore[attr-defined]

    def get(self, name: str, feature: str) -> np.floating:
        """The feature as a NumPy scalar of the object's dtype (as upstream's ``state.get``)."""
        return self.obj(name).get(feature)

    def names(self, type_name: str | None = None) -> tuple[str, ...]:
        """Object names (of one type), in sorted order (upstream's iteration order)."""
        return tuple(o.name for o in self.objects if type_name is None or o.type.name == type_name)

    def type_of(self, name: str) -> str:
        return self.obj(name).type.name

    def extra_value(self, key: str, default: Any = None) -> Any:
        return dict(self.extra).get(key, default)

    # update
    def set(self, name: str, **features: float) -> "State":
        """A new state with ``features`` of ``name`` replaced (cast to the object's dtype)."""
        o = self.obj(name)
        vals = list(o.values)
        for f, v in features.items():
            vals[o.index(f)] = float(v)
        new = ObjectState(o.name, o.type, o.dtype, tuple(vals))
        return State(tuple(new if x.name == name else x for x in self.objects), self.extra)

    def with_extra(self, **items: Any) -> "State":
        d = dict(self.extra)
        d.update(items)
        return State(self.objects, tuple(sorted(d.items())))

    # comparison and serialisation
    def allclose(self, other: "State", atol: float = 1e-9) -> bool:
        if self.names() != other.names():
            return False
        for a, b in zip(self.objects, other.objects):
            if a.type != b.type or a.dtype != b.dtype:
                return False
            if any(abs(x - y) > atol for x, y in zip(a.values, b.values) if not (math.isinf(x) and x == y)):
                return False
        return True

    def max_abs_diff(self, other: "State") -> float:
        return max((abs(x - y) for a, b in zip(self.objects, other.objects) for x, y in zip(a.values, b.values) if x != y), default=0.0)

    def to_json(self) -> dict:
        out: dict[str, Any] = {"objects": [o.to_json() for o in self.objects]}
        for k, v in self.extra:
            out[k] = v
        return out

    @staticmethod
    def from_json(data: Mapping[str, Any], types: Mapping[str, ObjectType]) -> "State":
        """A state from the fixtures' ``{"objects": [...], ...}`` form (other keys go to ``extra``)."""
        objs = []
        for od in data["objects"]:
            t = types.get(od["type"])
            if t is None:
                raise ValueError(f"unknown object type {od['type']!r}")
            feats = od["features"]
            if tuple(feats) != t.features:
                raise ValueError(f"object {od['name']}: features {list(feats)} != {list(t.features)}")
            objs.append(ObjectState(od["name"], t, od.get("dtype", "float64"), tuple(_read_float(feats[f]) for f in t.features)))
        extra = tuple(sorted((k, v) for k, v in data.items() if k != "objects"))
        return State(tuple(objs), extra)


FeatureDicts = dict[str, dict[str, float]]


def _feature_dicts(state: State) -> FeatureDicts:
    return {o.name: dict(zip(o.type.features, o.values)) for o in state.objects}


_cached_feature_dicts = functools.lru_cache(maxsize=512)(_feature_dicts)


def feature_dicts(state: State) -> FeatureDicts:
    """``{object: {feature: value}}``: the form the rule modules (``blocks/world.py``,
    ``painting/world.py``) compute on. Cached per state, so treat the result as read-only
    (a state whose ``extra`` is unhashable, e.g. a fixture's lists, is not cached)."""
    try:
        return _cached_feature_dicts(state)
    except TypeError:  # unhashable extra
        return _feature_dicts(state)


def state_from_dicts(d: Mapping[str, Mapping[str, float]], like: State) -> State:
    """The :class:`State` of feature dictionaries ``d``, with the objects, types, dtypes and
    ``extra`` of ``like`` (the values are cast to each object's dtype)."""
    return State(tuple(ObjectState(o.name, o.type, o.dtype, tuple(d[o.name][f] for f in o.type.features)) for o in like.objects), like.extra)


# ----------------------------------------------------------------------------- atoms


@dataclass(frozen=True)
class Predicate:
    """A predicate as upstream defines it: typed arguments and a Python truth function."""

    name: str
    arg_types: tuple[str, ...]
    holds: Callable[[State, tuple[str, ...]], bool] = field(compare=False, repr=False)


@dataclass(frozen=True, order=True)
class GroundAtom:
    """``Covers(block0:block, target0:target)``: a predicate over typed objects."""

    predicate: str
    args: tuple[tuple[str, str], ...] = ()

    def __str__(self) -> str:
        return f"{self.predicate}(" + ", ".join(f"{n}:{t}" for n, t in self.args) + ")"

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n for n, _ in self.args)

    @staticmethod
    def parse(text: str) -> "GroundAtom":
        m = re.fullmatch(r"\s*(\w+)\((.*)\)\s*", text)
        if not m:
            raise ValueError(f"not a ground atom: {text!r}")
        args = []
        for part in filter(None, (p.strip() for p in m.group(2).split(","))):
            n, _, t = part.partition(":")
            args.append((n.strip(), t.strip()))
        return GroundAtom(m.group(1), tuple(args))


def snake(name: str) -> str:
    """``OnTable`` -> ``on_table``, ``IsBoxColor`` -> ``is_box_color``."""
    return re.sub(r"(?<!^)(?=[A-Z])", "_", name).lower()


@dataclass(frozen=True)
class Task:
    init: State
    goal: tuple[GroundAtom, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "goal", tuple(sorted(self.goal, key=str)))


# ----------------------------------------------------------------------------- model


@dataclass(frozen=True)
class ActionSpace:
    """A float32 Box: bounds are stored as their float32 values."""

    low: tuple[float, ...]
    high: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.low) != len(self.high):
            raise ValueError("action bounds of different lengths")
        object.__setattr__(self, "low", _cast(self.low, "float32"))
        object.__setattr__(self, "high", _cast(self.high, "float32"))

    @property
    def shape(self) -> tuple[int]:
        return (len(self.low),)

    def contains(self, action: np.ndarray) -> bool:
        a = np.asarray(action)
        return a.shape == self.shape and bool(np.all(a >= np.float32(self.low)) and np.all(a <= np.float32(self.high)))

    def clip(self, values: Sequence[float]) -> np.ndarray:
        """``values`` clipped to the box and cast to float32."""
        a = np.clip(np.asarray(values, dtype=np.float64), np.asarray(self.low), np.asarray(self.high))
        return a.astype(np.float32)


@dataclass(frozen=True)
class PrimitiveAction:
    """How one KB primitive fills a model's action vector (one primitive call per step).

    The call's integer arguments, divided by the model's ``scale``, go to the action
    entries ``slots`` in order; ``fixed`` sets further entries (``((4, 1.0),)``); every
    other entry keeps the model's ``action_default``. ``blocks``: ``pick_at(X, Y, Z)`` is
    ``PrimitiveAction((0, 1, 2), ((3, 0.0),))``, the action ``(x, y, z, fingers=0)``.
    """

    slots: tuple[int, ...]
    fixed: tuple[tuple[int, float], ...] = ()

    @property
    def arity(self) -> int:
        return len(self.slots)


def primitive_arities(actions: Mapping[str, PrimitiveAction]) -> dict[str, int]:
    """``EnvModel.primitives`` of a model whose primitives are :class:`PrimitiveAction` s."""
    return {name: a.arity for name, a in actions.items()}


class EnvModel:
    """An environment's specification: types, predicates, tasks and a pure transition."""

    name: ClassVar[str] = ""
    types: ClassVar[tuple[ObjectType, ...]] = ()
    predicates: ClassVar[tuple[Predicate, ...]] = ()
    goal_predicates: ClassVar[tuple[str, ...]] = ()
    action_space: ClassVar[ActionSpace]
    #: KB primitive name -> arity (integer arguments, scaled by ``scale``)
    primitives: ClassVar[Mapping[str, int]] = {}
    #: S0 feature values are ``round(value * scale)``
    scale: ClassVar[int] = 10**6
    #: KB primitive -> how it fills the action; a model that declares these gets
    #: :meth:`action_from_calls` (set ``primitives = primitive_arities(...)`` to match)
    primitive_actions: ClassVar[Mapping[str, PrimitiveAction]] = {}
    #: the action entries no primitive sets (default: all 0)
    action_default: ClassVar[tuple[float, ...]] = ()

    # --- to implement
    def generate_tasks(self, rng: np.random.Generator, num: int, split: str) -> list[Task]:
        raise NotImplementedError

    def transition(self, state: State, action: np.ndarray) -> State:
        raise NotImplementedError

    def action_from_calls(self, calls: tuple[PrimitiveCall, ...], state: State) -> np.ndarray:
        """The float32 action of one step's primitive calls.

        Provided for models that declare :attr:`primitive_actions`: exactly one call per
        step, laid out by its :class:`PrimitiveAction` and clipped to the action space (cast
        to float32, as upstream's Box holds actions). Other models implement it.
        """
        if not self.primitive_actions:
            raise NotImplementedError
        if len(calls) != 1:
            raise DomainError(f"{self.name}: one {' or '.join(self.primitive_actions)} call per step expected, got {[c.render() for c in calls]}")
        call = calls[0]
        layout = self.primitive_actions.get(call.name)
        if layout is None:
            raise DomainError(f"the {self.name} adapter has no primitive {call.name!r} (has: {', '.join(self.primitive_actions)})")
        if len(call.args) != layout.arity:
            raise DomainError(f"primitive {call.name} takes {layout.arity} integer argument(s), got {call.render()}")
        action = list(self.action_default) if self.action_default else [0.0] * self.action_space.shape[0]
        for i, v in zip(layout.slots, call.args):
            action[i] = v / self.scale
        for i, v in layout.fixed:
            action[i] = v
        return self.action_space.clip(action)

    # --- provided
    def type_map(self) -> dict[str, ObjectType]:
        return {t.name: t for t in self.types}

    def predicate(self, name: str) -> Predicate:
        for p in self.predicates:
            if p.name == name:
                return p
        raise KeyError(f"{self.name} has no predicate {name!r}")

    def holds(self, atom: GroundAtom, state: State) -> bool:
        return bool(self.predicate(atom.predicate).holds(state, atom.names))

    def goal_reached(self, goal: Iterable[GroundAtom], state: State) -> bool:
        return all(self.holds(a, state) for a in goal)

    def abstract(self, state: State) -> list[str]:
        """Sorted strings of every ground atom that holds (upstream's ``utils.abstract``)."""
        out = []
        for p in self.predicates:
            pools = [state.names(t) for t in p.arg_types]
            for combo in itertools.product(*pools):
                if p.holds(state, tuple(combo)):
                    out.append(str(GroundAtom(p.name, tuple(zip(combo, p.arg_types)))))
        return sorted(out)

    def state_from_json(self, data: Mapping[str, Any]) -> State:
        return State.from_json(data, self.type_map())

    def check_action(self, action: np.ndarray) -> np.ndarray:
        a = np.asarray(action)
        if a.dtype != np.float32 or not self.action_space.contains(a):
            raise DomainError(f"{self.name}: action {a!r} is not a float32 point of the action space")
        return a

    def check_calls(self, calls: tuple[PrimitiveCall, ...]) -> None:
        for call in calls:
            arity = self.primitives.get(call.name)
            if arity is None:
                raise DomainError(f"the {self.name} adapter has no primitive {call.name!r} (has: {', '.join(self.primitives)})")
            if len(call.args) != arity or not all(isinstance(a, int) and not isinstance(a, bool) for a in call.args):
                raise DomainError(f"primitive {call.name} takes {arity} integer argument(s), got {call.render()}")

    # --- S0
    def scaled(self, value: float) -> int:
        return int(math.floor(float(value) * self.scale + 0.5)) + 0

    def s0_facts(self, state: State, goal: Iterable[GroundAtom]) -> tuple[tuple, ...]:
        facts: list[tuple] = []
        for o in state.objects:
            facts.append(("obj", o.name, o.type.name))
            for f, v in zip(o.type.features, o.values):
                if math.isfinite(v):
                    facts.append(("feat", o.name, f, self.scaled(v)))
        for a in goal:
            facts.append(("goal_" + snake(a.predicate), *a.names))
        return tuple(facts)

    def describe_state(self, state: State) -> str:
        parts = []
        for o in state.objects:
            parts.append(o.name + "(" + ", ".join(f"{f}={v:.4g}" for f, v in zip(o.type.features, o.values)) + ")")
        return " ".join(parts)
