"""S0 for MetaWorld: the 39-dim observation as named fields, emitted as quantized integer facts.

MetaWorld v3 observations (goal observable, as in the MT benchmarks) are

====================  =========  ==============================================
slice                 name       meaning
====================  =========  ==============================================
``obs[0:3]``          hand       end-effector position (m)
``obs[3]``            opening    gripper opening, 0 (closed) .. 1 (open)
``obs[4:7]``          obj1       first object position (m)
``obs[7:11]``         obj1 quat  its orientation (w, x, y, z)
``obs[11:14]``        obj2       second object position (zeros when absent)
``obs[14:18]``        obj2 quat  its orientation (zeros when absent)
``obs[18:36]``        previous   the same 18 numbers one step earlier (not emitted)
``obs[36:39]``        goal       goal position (m)
====================  =========  ==============================================

Raw facts (declared in ``contract.kb``):

* ``task_name(T)``: the task, e.g. ``reach_v3`` (MT benchmarks are task-conditioned);
* ``pos(P, A, V)``: part ``P`` in {hand, obj1, obj2, goal}, axis ``A`` in {x, y, z},
  ``V`` in millimetres rounded to a multiple of ``pos_mm`` (default 5);
* ``quat(P, C, V)``: part in {obj1, obj2}, component ``C`` in {qw, qx, qy, qz}, value
  x1000 rounded to a multiple of ``quat_milli`` (default 50);
* ``opening(V)``: gripper opening in percent rounded to a multiple of ``open_pct`` (default 5).

One fact per coordinate keeps clingo's symbol table bounded (a coordinate takes a few
hundred values, so ``pos(hand, x, 120)`` repeats across steps and episodes instead of
every (x, y, z) triple becoming a new symbol), and quantization makes consecutive states
repeat so the engine's decision cache hits while the hand is still or slow. The
previous-frame half of the vector is not emitted: the KB sees the present only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

AXES = ("x", "y", "z")
QCOMP = ("qw", "qx", "qy", "qz")
#: part name -> first index of its xyz slice in the observation vector
POS_SLICES = {"hand": 0, "obj1": 4, "obj2": 11, "goal": 36}
#: part name -> first index of its quaternion slice
QUAT_SLICES = {"obj1": 7, "obj2": 14}
OPENING = 3
OBS_DIM = 39


@dataclass(frozen=True)
class Quantization:
    #: objects and goal, mm
    pos_mm: int = 5
    #: the hand, mm
    hand_mm: int = 5
    quat_milli: int = 50
    open_pct: int = 5


DEFAULT_Q = Quantization()


def quantize(value: float, step: int) -> int:
    """Round ``value`` to the nearest multiple of ``step`` (halves away from -inf, no banker's rounding)."""
    q = int(math.floor(value / step + 0.5)) * step
    return q + 0  # no negative zero


def named(obs: Sequence[float]) -> dict[str, tuple[float, ...]]:
    """The observation's fields by name (metres, unit quaternions, opening 0..1)."""
    if len(obs) != OBS_DIM:
        raise ValueError(f"a MetaWorld observation has {OBS_DIM} numbers, got {len(obs)}")
    out: dict[str, tuple[float, ...]] = {p: tuple(float(v) for v in obs[i : i + 3]) for p, i in POS_SLICES.items()}
    out.update({f"{p}_quat": tuple(float(v) for v in obs[i : i + 4]) for p, i in QUAT_SLICES.items()})
    out["opening"] = (float(obs[OPENING]),)
    return out


def raw_facts(obs: Sequence[float], task: str, q: Quantization = DEFAULT_Q) -> tuple[tuple, ...]:
    """S0 facts of one observation, in a fixed order."""
    if len(obs) != OBS_DIM:
        raise ValueError(f"a MetaWorld observation has {OBS_DIM} numbers, got {len(obs)}")
    return facts_of(_floats(obs), task, q)


def facts_of(v: list[float], task: str, q: Quantization = DEFAULT_Q) -> tuple[tuple, ...]:
    """:func:`raw_facts` of an observation already given as its 39 Python floats."""
    plan = _PLANS.get(q)
    if plan is None:
        plan = _PLANS[q] = _plan(q)
    floor = math.floor  # quantize(), inlined: same arithmetic
    # in the order of a State (kintsugi.facts): opening, pos, quat, task_name, each by its
    # text arguments (the plan's order); a state is then made from them without sorting
    facts = [("opening", quantize(v[OPENING] * 100.0, q.open_pct))]
    facts += [(pred, part, axis, int(floor(v[i] * 1000.0 / step + 0.5)) * step + 0) for pred, part, axis, i, step in plan]
    facts.append(("task_name", task))
    return tuple(facts)


#: per quantization, the emitted coordinates in order: (predicate, part, axis, index, step)
_PLANS: dict[Quantization, list[tuple]] = {}


def _plan(q: Quantization) -> list[tuple]:
    out = []
    for part, i in POS_SLICES.items():
        step = q.hand_mm if part == "hand" else q.pos_mm
        out += [("pos", part, axis, i + k, step) for k, axis in enumerate(AXES)]
    for part, i in QUAT_SLICES.items():
        out += [("quat", part, comp, i + k, q.quat_milli) for k, comp in enumerate(QCOMP)]
    return sorted(out, key=lambda e: e[:3])  # by predicate, part, axis: the order of a State


def _floats(obs: Sequence[float]) -> list[float]:
    """The observation as Python floats (the same doubles; indexing a NumPy array element by
    element is several times slower than one ``tolist``)."""
    tolist = getattr(obs, "tolist", None)
    if tolist is not None and getattr(getattr(obs, "dtype", None), "kind", None) == "f":
        return tolist()  # a float array's elements come out as Python floats (the same doubles)
    return [float(x) for x in (tolist() if tolist is not None else obs)]


def describe(obs: Sequence[float]) -> str:
    """A one-line human summary of an observation (mm), for logs."""
    if len(obs) != OBS_DIM:
        raise ValueError(f"a MetaWorld observation has {OBS_DIM} numbers, got {len(obs)}")
    return describe_floats(_floats(obs))


def describe_floats(v: list[float]) -> str:
    """:func:`describe` of an observation already given as its 39 Python floats."""

    def mm(i: int) -> str:
        return f"({1000 * v[i]:.0f}, {1000 * v[i + 1]:.0f}, {1000 * v[i + 2]:.0f})"

    return f"hand {mm(POS_SLICES['hand'])} open {100 * v[OPENING]:.0f}% obj1 {mm(POS_SLICES['obj1'])} obj2 {mm(POS_SLICES['obj2'])} goal {mm(POS_SLICES['goal'])}"
