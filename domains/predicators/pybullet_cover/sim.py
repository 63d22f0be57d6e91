"""The PyBullet scene of pybullet_cover: a Franka Panda (``pybullet_data``'s
``franka_panda/panda.urdf``) over a table with the two cover blocks and two thin targets,
in DIRECT mode, with pybullet's own inverse kinematics.

Geometry follows upstream (``PyBulletCoverEnv``): the cover line is world y = 0.4 + 0.7 *
pose at x = 1.35; the table top is at z = 0.2; blocks are 0.045 x (0.07 * w / 0.1) x 0.045
boxes of mass 0.5 and friction 1.2, targets the same with height 1e-4; the robot base is at
(0.8, 0.7441, 0.195); the hand points down (upstream's end-effector quaternion (0.7071,
0.7071, 0, 0) on its tool link, which is pybullet_data's ``panda_grasptarget`` frame turned
90 degrees about z, with the tool point 5 mm above it: pybullet_data's grasp target sits
0.105 m from the hand, upstream's tool point 0.1 m). A step sets position-control targets
for the 9 joints and runs 20 simulation steps; closing fingers attach the nearest block
whose closest points lie within 0.05 m of a finger with a contact normal along x (a fixed
constraint), opening fingers release it. Observations are read back as float32, as upstream.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from kintsugi.errors import DomainError

from ..common import ObjectState, State
from ..cover.predicates import BLOCK, ROBOT, ROBOT_NAME, TARGET
from ..cover.tasks import BLOCK_WIDTHS, TARGET_WIDTHS, WORKSPACE_X, WORKSPACE_Z

Y_LB, Y_UB = 0.4, 1.1
TABLE_HEIGHT = 0.2
OBJ_LEN_HGT = 0.045
MAX_OBJ_WIDTH = 0.07
OFFSET = 0.01
PICKPLACE_Z = TABLE_HEIGHT + OBJ_LEN_HGT * 0.5 + OFFSET
Z_THRESH = (PICKPLACE_Z + WORKSPACE_Z) / 2
TARGET_HEIGHT = 0.0001
OBJ_MASS = 0.5
OBJ_FRICTION = 1.2
BASE_POSE = (0.8, 0.7441, 0.195)
#: upstream's tool-link orientation expressed on pybullet_data's panda_grasptarget link
EE_ORN = (0.7071, -0.7071, 0.0, 0.0)
TOOL_OFFSET = 0.005
OPEN_FINGERS = 0.04
CLOSED_FINGERS = 0.03
SIM_STEPS_PER_ACTION = 20
GRASP_TOL = 0.05
FINGER_ACTION_TOL = 1e-4
MAX_WIDTH = max(max(BLOCK_WIDTHS), max(TARGET_WIDTHS))
ARM_JOINTS = (0, 1, 2, 3, 4, 5, 6, 9, 10)
LEFT_FINGER, RIGHT_FINGER = 9, 10
EE_LINK = 11
#: the Panda's usual "ready" configuration, the seed of the home-pose IK
READY = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, OPEN_FINGERS, OPEN_FINGERS)
#: upstream's Panda joint limits (the action space bounds of the fixtures), float32
JOINT_LOW = (-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973, 0.0, 0.0)
JOINT_HIGH = (2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973, 0.04, 0.04)


def pybullet_modules():
    try:
        import pybullet
        import pybullet_data
    except ImportError as e:
        raise DomainError(f"pybullet_cover needs pybullet ({e}); install it with: pip install -e '.[predicators]'") from None
    return pybullet, pybullet_data


def to_world_y(pose: float) -> float:
    return Y_LB + (Y_UB - Y_LB) * pose


def to_pose(y: float) -> float:
    return (y - Y_LB) / (Y_UB - Y_LB)


class Kinematics:
    """A robot alone in its own DIRECT client: forward and inverse kinematics only."""

    def __init__(self) -> None:
        p, pd = pybullet_modules()
        self.p = p
        self.cid = p.connect(p.DIRECT)
        self.robot = p.loadURDF(pd.getDataPath() + "/franka_panda/panda.urdf", basePosition=BASE_POSE, useFixedBase=True, physicsClientId=self.cid)
        self._home: list[float] | None = None

    def set_joints(self, q: Sequence[float]) -> None:
        for j, v in zip(ARM_JOINTS, q):
            self.p.resetJointState(self.robot, j, float(v), targetVelocity=0.0, physicsClientId=self.cid)

    def tool_pose(self, q: Sequence[float] | None = None) -> tuple[tuple[float, ...], tuple[float, ...]]:
        if q is not None:
            self.set_joints(q)
        return tool_pose(self.p, self.robot, self.cid)

    def inverse(self, xyz: Sequence[float], seed: Sequence[float], iters: int = 10) -> list[float]:
        """Arm joints (9, fingers copied from ``seed``) putting the tool point at ``xyz`` with
        the hand down: pybullet's damped-least-squares IK, restarted from its own answer until
        the tool point is within 10 um (usually one or two rounds)."""
        p = self.p
        target = (xyz[0], xyz[1], xyz[2] - TOOL_OFFSET)
        q = list(seed)
        for _ in range(iters):
            self.set_joints(q)
            sol = p.calculateInverseKinematics(self.robot, EE_LINK, target, EE_ORN, maxNumIterations=100, residualThreshold=1e-6, physicsClientId=self.cid)
            q = list(sol[:7]) + list(seed[7:9])
            pos, _ = self.tool_pose(q)
            if math.dist(pos, xyz) < 1e-5:
                break
        return q

    def home(self) -> list[float]:
        """The joints of the home pose (1.35, 0.75, 0.65), by IK from the Panda's ready pose, fingers open."""
        if self._home is None:
            q = self.inverse((WORKSPACE_X, (Y_LB + Y_UB) / 2, WORKSPACE_Z), READY)
            self._home = q[:7] + [OPEN_FINGERS, OPEN_FINGERS]
        return list(self._home)

    def reset_joints(self, hand: float, held: bool) -> list[float]:
        """Upstream's robot reset: home joints, then IK to (1.35, 0.4 + 0.7 hand, 0.65); fingers by held."""
        q = self.inverse((WORKSPACE_X, to_world_y(hand), WORKSPACE_Z), self.home())
        f = CLOSED_FINGERS if held else OPEN_FINGERS
        return q[:7] + [f, f]


def tool_pose(p: Any, robot: int, cid: int, fk: bool = True) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The tool point and orientation; ``fk=False`` reads the link state the simulator kept
    from its last step (as upstream's observations do, one substep behind the joints)."""
    ls = p.getLinkState(robot, EE_LINK, computeForwardKinematics=fk, physicsClientId=cid)
    pos, orn = p.multiplyTransforms(ls[4], ls[5], (0.0, 0.0, -TOOL_OFFSET), (0, 0, 0, 1))
    return tuple(pos), tuple(orn)


class CoverWorld:
    """The simulated scene; one per process, reset per episode."""

    def __init__(self) -> None:
        p, pd = pybullet_modules()
        self.p = p
        self.kin = Kinematics()
        self.cid = cid = p.connect(p.DIRECT)
        p.resetSimulation(physicsClientId=cid)
        p.loadURDF(pd.getDataPath() + "/plane.urdf", [0, 0, -1], useFixedBase=True, physicsClientId=cid)
        self.robot = p.loadURDF(pd.getDataPath() + "/franka_panda/panda.urdf", basePosition=BASE_POSE, useFixedBase=True, physicsClientId=cid)
        p.setGravity(0.0, 0.0, -10.0, physicsClientId=cid)
        table = p.createCollisionShape(p.GEOM_BOX, halfExtents=(0.3, 0.6, TABLE_HEIGHT / 2), physicsClientId=cid)
        self.table = p.createMultiBody(0, table, basePosition=(WORKSPACE_X, 0.75, TABLE_HEIGHT / 2), physicsClientId=cid)
        self.blocks = [self._box(w, OBJ_LEN_HGT) for w in BLOCK_WIDTHS]
        self.targets = [self._box(w, TARGET_HEIGHT) for w in TARGET_WIDTHS]
        self.widths = {b: w for b, w in zip(self.blocks + self.targets, BLOCK_WIDTHS + TARGET_WIDTHS)}
        self.names: dict[int, str] = {}
        self.constraint: int | None = None
        self.held: int | None = None
        self.obs: State | None = None
        self.fresh = True

    def _fresh_objects(self) -> None:
        """New block and target bodies, so that no contact or broad-phase history of an earlier
        episode reaches this one (an episode's trajectory does not depend on what ran before)."""
        for body in self.blocks + self.targets:
            self.p.removeBody(body, physicsClientId=self.cid)
        self.blocks = [self._box(w, OBJ_LEN_HGT) for w in BLOCK_WIDTHS]
        self.targets = [self._box(w, TARGET_HEIGHT) for w in TARGET_WIDTHS]

    def _box(self, width: float, height: float) -> int:
        p, cid = self.p, self.cid
        half = (OBJ_LEN_HGT / 2, width / MAX_WIDTH * MAX_OBJ_WIDTH / 2, height / 2)
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
        body = p.createMultiBody(OBJ_MASS, col, vis, basePosition=(10.0, 10.0, 0.0), physicsClientId=cid)
        p.changeDynamics(body, -1, lateralFriction=OBJ_FRICTION, physicsClientId=cid)
        return body

    # ------------------------------------------------------------------ reset
    def reset(self, state: State, use_joints: bool = False) -> State:
        """Upstream's reset: the robot by IK to the state's hand (or, with ``use_joints``, to
        the state's own ``simulator_state``), blocks at their poses (a held one 1 cm below
        the tool, attached), targets at theirs."""
        p, cid = self.p, self.cid
        if self.constraint is not None:
            p.removeConstraint(self.constraint, physicsClientId=cid)
        self.constraint = self.held = None
        self._fresh_objects()
        held_any = any(state.get(b, "grasp") != -1 for b in state.names("block"))
        joints = state.extra_value("simulator_state") if use_joints else None
        q = [float(v) for v in joints] if joints is not None else self.kin.reset_joints(float(state.get(ROBOT_NAME, "hand")), held_any)
        for j, v in zip(ARM_JOINTS, q):
            p.resetJointState(self.robot, j, v, targetVelocity=0.0, physicsClientId=cid)
        p.setJointMotorControlArray(self.robot, ARM_JOINTS, p.POSITION_CONTROL, targetPositions=q, physicsClientId=cid)
        tool_z = self.kin.tool_pose(q)[0][2] if joints is not None else WORKSPACE_Z
        self.names = {}
        for body, name in zip(self.blocks, state.names("block")):
            self.names[body] = name
            held = state.get(name, "grasp") != -1
            z = tool_z - OFFSET if held else TABLE_HEIGHT + OBJ_LEN_HGT * 0.5
            p.resetBasePositionAndOrientation(body, (WORKSPACE_X, to_world_y(float(state.get(name, "pose"))), z), (0, 0, 0, 1), physicsClientId=cid)
            p.resetBaseVelocity(body, (0, 0, 0), (0, 0, 0), physicsClientId=cid)
            if held:
                self.held = self.detect_held()
                if self.held != body:
                    raise DomainError(f"pybullet_cover: the initially held {name} is not between the fingers")
                self.attach()
        for body, name in zip(self.targets, state.names("target")):
            self.names[body] = name
            p.resetBasePositionAndOrientation(body, (WORKSPACE_X, to_world_y(float(state.get(name, "pose"))), TABLE_HEIGHT + OBJ_LEN_HGT * 0.5), (0, 0, 0, 1), physicsClientId=cid)
            p.resetBaseVelocity(body, (0, 0, 0), (0, 0, 0), physicsClientId=cid)
        self.fresh = True  # after a reset the link states are not yet computed
        self.obs = self.observe()
        return self.obs

    # ------------------------------------------------------------------ grasping
    def detect_held(self) -> int | None:
        p, cid = self.p, self.cid
        best, best_d = None, float("inf")
        for body in sorted(b for b in self.blocks if b in self.names):
            for finger, normal in ((LEFT_FINGER, (1.0, 0.0, 0.0)), (RIGHT_FINGER, (-1.0, 0.0, 0.0))):
                for pt in p.getClosestPoints(bodyA=self.robot, bodyB=body, distance=GRASP_TOL, linkIndexA=finger, physicsClientId=cid):
                    score = float(np.dot(normal, pt[7]))
                    if abs(score) < 0.9:
                        continue
                    if pt[8] < best_d:
                        best, best_d = body, pt[8]
        return best

    def attach(self) -> None:
        p, cid = self.p, self.cid
        ls = p.getLinkState(self.robot, EE_LINK, physicsClientId=cid)
        inv = p.invertTransform(ls[0], ls[1])
        obj = p.getBasePositionAndOrientation(self.held, physicsClientId=cid)
        rel = p.invertTransform(*p.multiplyTransforms(inv[0], inv[1], obj[0], obj[1]))
        self.constraint = p.createConstraint(self.robot, EE_LINK, self.held, -1, p.JOINT_FIXED, (0, 0, 0), (0, 0, 0), rel[0], (0, 0, 0, 1), rel[1], physicsClientId=cid)

    # ------------------------------------------------------------------ stepping
    def step(self, action: np.ndarray, regions: list[tuple[float, float]]) -> State:
        """One upstream step: the hand-region check on the commanded pose, then 20 simulation steps."""
        assert self.obs is not None
        p, cid = self.p, self.cid
        q = [float(v) for v in action]
        (_, ry, rz), _ = self.kin.tool_pose(q)
        hand = to_pose(ry)
        if rz < Z_THRESH and not any(lb <= hand <= ub for lb, ub in regions):
            return self.obs
        p.setJointMotorControlArray(self.robot, ARM_JOINTS, p.POSITION_CONTROL, targetPositions=q, physicsClientId=cid)
        for _ in range(SIM_STEPS_PER_ACTION):
            p.stepSimulation(physicsClientId=cid)
        finger_delta = q[-1] - self.obs.extra_value("simulator_state")[7]
        if self.constraint is None and finger_delta < -FINGER_ACTION_TOL:
            self.held = self.detect_held()
            if self.held is not None:
                self.attach()
        if self.constraint is not None and finger_delta > FINGER_ACTION_TOL:
            p.removeConstraint(self.constraint, physicsClientId=cid)
            self.constraint = self.held = None
        self.obs = self.observe()
        return self.obs

    def observe(self) -> State:
        p, cid = self.p, self.cid
        (rx, ry, rz), _ = tool_pose(p, self.robot, cid, fk=self.fresh)
        self.fresh = False
        objs = [ObjectState(ROBOT_NAME, ROBOT, "float32", tuple(float(v) for v in np.array([to_pose(np.float32(ry)), np.float32(rx), np.float32(rz)], dtype=np.float32)))]
        for body, name in self.names.items():
            (_, y, _), _ = p.getBasePositionAndOrientation(body, physicsClientId=cid)
            dims = p.getVisualShapeData(body, physicsClientId=cid)[0][3]
            width = dims[1] / MAX_OBJ_WIDTH * MAX_WIDTH
            pose = to_pose(y)
            if body in self.blocks:
                grasp = -1.0
                if body == self.held and self.constraint is not None:
                    grasp = p.getConstraintInfo(self.constraint, physicsClientId=cid)[7][1] / (Y_UB - Y_LB)
                objs.append(ObjectState(name, BLOCK, "float32", (1.0, 0.0, width, pose, grasp)))
            else:
                objs.append(ObjectState(name, TARGET, "float32", (0.0, 1.0, width, pose)))
        joints = [float(s[0]) for s in p.getJointStates(self.robot, ARM_JOINTS, physicsClientId=cid)]
        return State(tuple(objs), (("simulator_state", joints),))

    def close(self) -> None:
        for c in (self.cid, self.kin.cid):
            try:
                self.p.disconnect(physicsClientId=c)
            except Exception:  # pragma: no cover - already gone
                pass


_WORLD: CoverWorld | None = None


def world() -> CoverWorld:
    """The process's scene (built on first use, then reset per episode)."""
    global _WORLD
    if _WORLD is None:
        _WORLD = CoverWorld()
    return _WORLD
