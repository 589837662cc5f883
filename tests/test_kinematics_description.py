"""The robot description file: every drive names a board joint that exists, and a file a
builder broke is one error naming the field."""

from __future__ import annotations

import tomllib

import pytest
from aharobot.kinematics import DEFAULT_DESCRIPTION, DescriptionError, load
from aharobot.kinematics.ik import ArmSolver
from aharobot.protocol import default_schema
from aharobot.protocol.boards import default_boards

DESCRIPTION = load()


def board_joints() -> dict[str, set[str]]:
    """Board name -> joint names, from protocol/boards.toml and the lift axis names."""
    out: dict[str, set[str]] = {}
    lift_axes = set(default_schema().conventions.lift_axis_names)
    for role in default_boards().values():
        joints = {j.name for j in role.joints} or (lift_axes if role.role == "lift" else set())
        for name in role.names:
            out[name] = joints
    return out


def test_every_drive_is_a_joint_of_a_board() -> None:
    boards = board_joints()
    base_boards = {d.board for d in DESCRIPTION.base.drives}
    for robot_joint, drive in DESCRIPTION.drives().items():
        if drive.board in base_boards:  # the wheeled base is not one of the ESP32 boards
            continue
        assert drive.board in boards, robot_joint
        assert drive.joint in boards[drive.board], robot_joint


def test_each_board_joint_drives_one_robot_joint() -> None:
    drives = [str(d) for d in DESCRIPTION.drives().values()]
    assert len(drives) == len(set(drives))
    assert {"lift.lift_left", "lift.lift_right", "head.pan", "head.tilt"} <= set(drives)


def test_arm_lengths_come_from_the_file(tmp_path) -> None:
    text = DEFAULT_DESCRIPTION.read_text()
    assert "origin.xyz = [0.29812, 0.0, 0.0]" in text
    longer = tmp_path / "longer.toml"
    longer.write_text(
        text.replace("origin.xyz = [0.29812, 0.0, 0.0]", "origin.xyz = [0.35, 0.0, 0.0]")
    )
    solver = ArmSolver(load(longer).arm("left").chain)
    assert solver.length1 == pytest.approx(0.35)
    data = tomllib.loads(text)
    assert ArmSolver(DESCRIPTION.arm("right").chain).length2 == pytest.approx(
        data["arms"]["right"]["joints"][3]["origin"]["xyz"][0]
    )


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        (
            'limits = [-1.57, 1.57]\ndrive = "right_arm.elbow"',
            'limits = [1.57, -1.57]\ndrive = "right_arm.elbow"',
            "arms.right.joints[2].limits",
        ),
        ('drive = "right_arm.shoulder"', 'drive = "shoulder"', "arms.right.joints[1].drive"),
        ('type = "prismatic"', 'type = "telescopic"', "arms.right.joints[0].type"),
        ("joint_signs = [1, -1, -1, -1, -1, -1]", "joint_signs = [1, -1]", "arms.left.joint_signs"),
        ("wheelbase = 0.44", "wheelbase = -0.44", "base.wheelbase"),
    ],
)
def test_a_broken_file_names_the_field(tmp_path, old, new, field) -> None:
    text = DEFAULT_DESCRIPTION.read_text()
    assert old in text
    path = tmp_path / "broken.toml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(DescriptionError) as caught:
        load(path)
    assert str(caught.value).startswith(f"{path}: {field}: ")


def test_a_structure_the_closed_form_cannot_solve_is_refused(tmp_path) -> None:
    text = DEFAULT_DESCRIPTION.read_text()
    tilted = text.replace("origin.rpy = [0.0, 0.0, 1.3852]", "origin.rpy = [0.2, 0.0, 1.3852]")
    path = tmp_path / "tilted.toml"
    path.write_text(tilted)
    with pytest.raises(DescriptionError, match="parallel to the lift"):
        ArmSolver(load(path).arm("right").chain)
