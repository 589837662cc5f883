"""The robot description read from TOML (`astra.toml` beside this module by default):
joint chains of the arms and the head, tool points, grippers, the base, and the board joint
that drives each robot joint. A file that cannot be used raises `DescriptionError` naming
the file and the field."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigFileError
from .transforms import Array, axis_rotation, mirror_y, pose, transform

DEFAULT_DESCRIPTION = Path(__file__).with_name("astra.toml")
JOINT_TYPES = ("revolute", "prismatic")
ARM_SIDES = ("left", "right")


class DescriptionError(ConfigFileError):
    """A robot description that cannot be used (exit code 2)."""


@dataclass(frozen=True)
class Drive:
    """The board joint that moves a robot joint: BOARD.JOINT of protocol/boards.toml."""

    board: str
    joint: str

    def __str__(self) -> str:
        return f"{self.board}.{self.joint}"


@dataclass(frozen=True)
class Joint:
    name: str
    kind: str  # "revolute" or "prismatic"
    origin: Array  # 4x4: this joint's frame in the previous one, at q = 0
    axis: Array  # unit vector in this joint's frame
    lower: float
    upper: float
    drive: Drive

    @property
    def revolute(self) -> bool:
        return self.kind == "revolute"

    def motion(self, q: float) -> Array:
        """The child frame in this joint's frame with the joint at q."""
        if self.revolute:
            return transform(axis_rotation(self.axis, q))
        return transform(translation=self.axis * q)


@dataclass(frozen=True)
class Chain:
    """Joints from the base frame outwards, and tool frames fixed in the last joint's frame."""

    name: str
    joints: tuple[Joint, ...]
    tools: dict[str, Array] = field(default_factory=dict)
    default_tool: str | None = None

    @property
    def names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def lower(self) -> Array:
        return np.array([j.lower for j in self.joints])

    @property
    def upper(self) -> Array:
        return np.array([j.upper for j in self.joints])

    def tool(self, name: str | None = None) -> Array:
        key = name or self.default_tool
        if key is None:
            return np.eye(4)
        try:
            return self.tools[key]
        except KeyError:
            known = ", ".join(self.tools) or "none"
            raise DescriptionError(
                "description", None, f"{self.name}.tools", f"no tool {key!r} (tools: {known})"
            ) from None

    def frames(self, q: Array) -> list[Array]:
        """Each joint's frame in the base frame with the chain at q (before its own motion)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (len(self.joints),):
            raise ValueError(f"{self.name}: {len(self.joints)} joint values, got shape {q.shape}")
        out = []
        current = np.eye(4)
        for joint, value in zip(self.joints, q, strict=True):
            current = current @ joint.origin
            out.append(current)
            current = current @ joint.motion(value)
        return out

    def fk(self, q: Array, tool: str | None = None) -> Array:
        """The tool frame (4x4) in the base frame with the chain at q."""
        last = self.frames(q)[-1] @ self.joints[-1].motion(float(np.asarray(q)[-1]))
        return last @ self.tool(tool)

    def jacobian(self, q: Array, tool: str | None = None) -> Array:
        """Geometric Jacobian (6 x n) at the tool point: rows linear then angular velocity,
        both in the base frame."""
        frames = self.frames(q)
        tip = self.fk(q, tool)[:3, 3]
        jac = np.zeros((6, len(self.joints)))
        for i, (joint, frame) in enumerate(zip(self.joints, frames, strict=True)):
            axis = frame[:3, :3] @ joint.axis
            if joint.revolute:
                jac[:3, i] = np.cross(axis, tip - frame[:3, 3])
                jac[3:, i] = axis
            else:
                jac[:3, i] = axis
        return jac

    def within_limits(self, q: Array, margin: float = 0.0) -> bool:
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.lower - margin) and np.all(q <= self.upper + margin))


@dataclass(frozen=True)
class Gripper:
    """Two sliding fingers on one drive: the first along `axis` of the frame at `origin`
    (in the last wrist frame), the second opposite, each over `finger_travel` (m)."""

    origin: Array
    axis: Array
    finger_travel: tuple[float, float]
    drive: Drive


@dataclass(frozen=True)
class Arm:
    side: str
    chain: Chain
    gripper: Gripper | None


@dataclass(frozen=True)
class Base:
    """The wheeled base: its kind ("differential"), wheel spacing and size (m), and the
    drives of its left and right wheel."""

    kind: str
    wheelbase: float
    wheel_diameter: float
    drives: tuple[Drive, ...]


@dataclass(frozen=True)
class Description:
    name: str
    source: str
    arms: dict[str, Arm]
    head: Chain | None
    base: Base | None

    def arm(self, side: str) -> Arm:
        try:
            return self.arms[side]
        except KeyError:
            known = ", ".join(self.arms) or "none"
            raise DescriptionError(
                self.source, None, "arms", f"no arm {side!r} (arms: {known})"
            ) from None

    def drives(self) -> dict[str, Drive]:
        """Every robot joint ("right.elbow", "head.pan", "base.left") and its board joint."""
        out: dict[str, Drive] = {}
        for side, arm in self.arms.items():
            out.update({f"{side}.{j.name}": j.drive for j in arm.chain.joints})
            if arm.gripper is not None:
                out[f"{side}.gripper"] = arm.gripper.drive
        if self.head is not None:
            out.update({f"head.{j.name}": j.drive for j in self.head.joints})
        if self.base is not None:
            out.update({f"base.{d.joint}": d for d in self.base.drives})
        return out


# -- reading ------------------------------------------------------------------------------
class _Reader:
    """Typed access to the parsed TOML with errors that name the file and the field."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, where: str, reason: str) -> DescriptionError:
        return DescriptionError(self.source, None, where, reason)

    def table(self, data: Any, where: str) -> dict[str, Any]:
        if not isinstance(data, dict):
            raise self.fail(where, "must be a table")
        return data

    def number(
        self, data: dict[str, Any], key: str, where: str, *, positive: bool = False
    ) -> float:
        value = data.get(key)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(f"{where}.{key}", "must be a number")
        if not np.isfinite(value) or (positive and value <= 0):
            raise self.fail(
                f"{where}.{key}", "must be a finite number" + (" > 0" if positive else "")
            )
        return float(value)

    def vector(self, data: dict[str, Any], key: str, where: str, size: int) -> Array:
        value = data.get(key)
        if (
            not isinstance(value, list)
            or len(value) != size
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
            or not np.all(np.isfinite(value))
        ):
            raise self.fail(f"{where}.{key}", f"must be a list of {size} finite numbers")
        return np.array(value, dtype=float)

    def unit(self, data: dict[str, Any], key: str, where: str) -> Array:
        v = self.vector(data, key, where, 3)
        norm = np.linalg.norm(v)
        if norm < 1e-9:
            raise self.fail(f"{where}.{key}", "must not be the zero vector")
        return v / norm

    def origin(self, data: dict[str, Any], where: str) -> Array:
        table = self.table(data, where)
        return pose(self.vector(table, "xyz", where, 3), self.vector(table, "rpy", where, 3))

    def drive(self, value: Any, where: str) -> Drive:
        if not isinstance(value, str) or value.count(".") != 1 or "" in value.split("."):
            raise self.fail(where, f"must be BOARD.JOINT, got {value!r}")
        board, joint = value.split(".")
        return Drive(board, joint)

    def joint(self, data: Any, where: str) -> Joint:
        table = self.table(data, where)
        name = table.get("name")
        if not isinstance(name, str) or not name:
            raise self.fail(f"{where}.name", "must be a name")
        kind = table.get("type")
        if kind not in JOINT_TYPES:
            raise self.fail(f"{where}.type", f"must be one of {', '.join(JOINT_TYPES)}")
        lower, upper = self.vector(table, "limits", where, 2)
        if not lower < upper:
            raise self.fail(f"{where}.limits", "must be [lower, upper] with lower < upper")
        return Joint(
            name=name,
            kind=kind,
            origin=self.origin(table.get("origin"), f"{where}.origin"),
            axis=self.unit(table, "axis", where),
            lower=lower,
            upper=upper,
            drive=self.drive(table.get("drive"), f"{where}.drive"),
        )

    def chain(self, name: str, data: Any, where: str) -> Chain:
        if not isinstance(data, list) or not data:
            raise self.fail(where, "must be a non-empty array of joint tables")
        joints = tuple(self.joint(j, f"{where}[{i}]") for i, j in enumerate(data))
        names = [j.name for j in joints]
        if len(set(names)) != len(names):
            raise self.fail(where, f"joint names repeat: {', '.join(names)}")
        return Chain(name, joints)

    def tools(self, data: Any, where: str) -> tuple[dict[str, Array], str | None]:
        if data is None:
            return {}, None
        table = self.table(data, where)
        tools = {k: self.origin(v, f"{where}.{k}") for k, v in table.items() if k != "default"}
        default = table.get("default", next(iter(tools), None))
        if default is not None and default not in tools:
            raise self.fail(f"{where}.default", f"names no tool of this table: {default!r}")
        return tools, default

    def gripper(self, data: Any, where: str) -> Gripper | None:
        if data is None:
            return None
        table = self.table(data, where)
        low, high = self.vector(table, "finger_travel", where, 2)
        if not 0 <= low < high:
            raise self.fail(f"{where}.finger_travel", "must be [low, high] with 0 <= low < high")
        return Gripper(
            origin=self.origin(table.get("origin"), f"{where}.origin"),
            axis=self.unit(table, "axis", where),
            finger_travel=(low, high),
            drive=self.drive(table.get("drive"), f"{where}.drive"),
        )

    def arm(self, side: str, data: dict[str, Any], arms: dict[str, Arm]) -> Arm:
        where = f"arms.{side}"
        table = self.table(data, where)
        if "mirror_of" in table:
            return self.mirrored_arm(side, table, arms)
        chain = self.chain(side, table.get("joints"), f"{where}.joints")
        tools, default = self.tools(table.get("tools"), f"{where}.tools")
        chain = Chain(side, chain.joints, tools, default)
        return Arm(side, chain, self.gripper(table.get("gripper"), f"{where}.gripper"))

    def mirrored_arm(self, side: str, table: dict[str, Any], arms: dict[str, Arm]) -> Arm:
        where = f"arms.{side}"
        other = arms.get(table["mirror_of"])
        if other is None:
            raise self.fail(f"{where}.mirror_of", "must name an arm described before this one")
        n = len(other.chain.joints)
        signs = self.vector(table, "joint_signs", where, n)
        if not np.all(np.abs(signs) == 1.0):
            raise self.fail(f"{where}.joint_signs", "each sign must be 1 or -1")
        drives = table.get("drives")
        if not isinstance(drives, list) or len(drives) != n:
            raise self.fail(f"{where}.drives", f"must list {n} BOARD.JOINT names")
        joints = tuple(
            mirrored_joint(j, s, self.drive(d, f"{where}.drives[{i}]"))
            for i, (j, s, d) in enumerate(zip(other.chain.joints, signs, drives, strict=True))
        )
        tools = {k: mirror_y(t) for k, t in other.chain.tools.items()}
        chain = Chain(side, joints, tools, other.chain.default_tool)
        gripper = None
        if other.gripper is not None:
            g = other.gripper
            drive = self.drive(table.get("gripper_drive"), f"{where}.gripper_drive")
            gripper = Gripper(mirror_y(g.origin), mirror_axis(g.axis), g.finger_travel, drive)
        return Arm(side, chain, gripper)


def mirror_axis(axis: Array) -> Array:
    return axis * np.array([1.0, -1.0, 1.0])


def mirrored_joint(joint: Joint, sign: float, drive: Drive) -> Joint:
    """The joint mirrored in the base's x-z plane, its value's sense times `sign`: with every
    joint mirrored, FK_mirrored(q) = S FK(sign * q) S (S = diag(1, -1, 1))."""
    # S Rot(a, t) S = Rot(-S a, t) (a reflection reverses turning); S Trans(a t) S = Trans(S a t)
    axis = mirror_axis(joint.axis) * (-sign if joint.revolute else sign)
    lower, upper = (joint.lower, joint.upper) if sign > 0 else (-joint.upper, -joint.lower)
    return Joint(joint.name, joint.kind, mirror_y(joint.origin), axis, lower, upper, drive)


def load(path: str | Path | None = None) -> Description:
    """Read a robot description (the AhaRobot's, beside this module, by default)."""
    path = Path(path) if path is not None else DEFAULT_DESCRIPTION
    source = str(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise DescriptionError(source, None, None, f"cannot read: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise DescriptionError(source, None, None, f"not valid TOML: {exc}") from None
    reader = _Reader(source)
    robot = reader.table(data.get("robot", {}), "robot")
    arms: dict[str, Arm] = {}
    arm_tables = reader.table(data.get("arms", {}), "arms")
    # Plain arms first, so that a mirrored one finds the arm it mirrors.
    for side in sorted(arm_tables, key=lambda s: "mirror_of" in arm_tables[s]):
        if side not in ARM_SIDES:
            raise reader.fail(f"arms.{side}", f"an arm is one of {', '.join(ARM_SIDES)}")
        arms[side] = reader.arm(side, arm_tables[side], arms)
    head = None
    if "head" in data:
        head_table = reader.table(data["head"], "head")
        head = reader.chain("head", head_table.get("joints"), "head.joints")
    base = None
    if "base" in data:
        table = reader.table(data["base"], "base")
        drives = table.get("drives")
        if not isinstance(drives, list) or len(drives) != 2:
            raise reader.fail("base.drives", "must list the left and the right wheel's drive")
        base = Base(
            kind=str(table.get("type", "differential")),
            wheelbase=reader.number(table, "wheelbase", "base", positive=True),
            wheel_diameter=reader.number(table, "wheel_diameter", "base", positive=True),
            drives=tuple(reader.drive(d, f"base.drives[{i}]") for i, d in enumerate(drives)),
        )
    return Description(
        str(robot.get("name", "robot")), source, {s: arms[s] for s in sorted(arms)}, head, base
    )
