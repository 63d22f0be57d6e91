"""Cover's object types and predicates, as upstream defines them (plain functions of the state).

These are the environment's own predicates: they judge success. The KB computes its L1
predicates itself from the scaled S0 facts (``kb/predicators/cover/cover.kb``).
"""

from __future__ import annotations

from ..common import ObjectType, Predicate, State

BLOCK = ObjectType("block", ("is_block", "is_target", "width", "pose", "grasp"))
TARGET = ObjectType("target", ("is_block", "is_target", "width", "pose"))
ROBOT = ObjectType("robot", ("hand", "pose_x", "pose_z"))
ROBOT_NAME = "robby"


def covers(state: State, args: tuple[str, ...]) -> bool:
    """The block's interval contains the target's (both non-strict) and the block is not held."""
    b, t = args
    bp, bw = state.get(b, "pose"), state.get(b, "width")
    tp, tw = state.get(t, "pose"), state.get(t, "width")
    return bool(bp - bw / 2 <= tp - tw / 2 and bp + bw / 2 >= tp + tw / 2 and state.get(b, "grasp") == -1)


def holding(state: State, args: tuple[str, ...]) -> bool:
    return bool(state.get(args[0], "grasp") != -1)


def hand_empty(state: State, args: tuple[str, ...]) -> bool:
    return all(state.get(b, "grasp") == -1 for b in state.names("block"))


def exists(state: State, args: tuple[str, ...]) -> bool:
    return args[0] in state


PREDICATES = (
    Predicate("Covers", ("block", "target"), covers),
    Predicate("HandEmpty", (), hand_empty),
    Predicate("Holding", ("block",), holding),
    Predicate("IsBlock", ("block",), exists),
    Predicate("IsTarget", ("target",), exists),
)
GOAL_PREDICATES = ("Covers",)
