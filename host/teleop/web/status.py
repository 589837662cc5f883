"""The robot's status (`aharobot.robot.RobotStatus`) as the JSON the page shows: every
board's flags and joints (position, target, torque, faults), the base, and whether the
whole robot is e-stopped. SI units (rad, m) with the joint kind, so the page formats them."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ...board import JointState
    from ...robot import RobotStatus


def _faults(state: JointState) -> list[str]:
    fault = state.fault
    return [f.name.lower() for f in type(fault) if fault & f and f.name]


def joint_json(name: str, state: JointState) -> dict[str, Any]:
    return {
        "name": name,
        "kind": state.joint.kind,
        "q": state.q,
        "target": state.q_r,
        "torque": state.torque_on,
        "moving": state.moving,
        "faults": _faults(state),
    }


def status_json(status: RobotStatus) -> dict[str, Any]:
    boards = [
        {
            "name": board.name,
            "role": board.role,
            "flags": board.flags,
            "estopped": board.estopped,
            "stopped": board.stopped,
            "joints": [joint_json(name, state) for name, state in board.joints.items()],
        }
        for board in status.boards.values()
    ]
    base = None
    if status.base is not None:
        b = status.base
        base = {
            "enabled": b.enabled,
            "estopped": b.estopped,
            "fault": b.fault,
            "v": b.odometry.v,
            "w": b.odometry.w,
            "distance": b.odometry.distance_m,
            "wheels": [{"name": w.name, "state": w.state, "errors": w.errors} for w in b.wheels],
        }
    return {
        "boards": boards,
        "base": base,
        "problems": status.problems,
        "all_stopped": status.all_stopped,
        "any_estopped": any(board.estopped for board in status.boards.values())
        or bool(base and base["estopped"]),
    }
