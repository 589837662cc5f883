"""A URDF written from the robot description: the arms (the left one as its mirrored
chain), their tool frames and the head, as fixed and moving joints between empty links.
Kinematics only (no meshes, no inertias): for viewers and for checking these kinematics
against another implementation."""

from __future__ import annotations

from xml.etree import ElementTree as ET

from .description import Chain, Description
from .transforms import Array, matrix_rpy

BASE_LINK = "base_link"


def _numbers(values: Array) -> str:
    return " ".join(repr(float(v)) for v in values)


def _joint(
    robot: ET.Element, name: str, kind: str, parent: str, child: str, origin: Array
) -> ET.Element:
    ET.SubElement(robot, "link", name=child)
    joint = ET.SubElement(robot, "joint", name=name, type=kind)
    ET.SubElement(
        joint, "origin", xyz=_numbers(origin[:3, 3]), rpy=_numbers(matrix_rpy(origin[:3, :3]))
    )
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)
    return joint


def _chain(robot: ET.Element, prefix: str, chain: Chain) -> str:
    parent = BASE_LINK
    for joint in chain.joints:
        child = f"{prefix}_{joint.name}"
        element = _joint(
            robot, f"{prefix}_{joint.name}_joint", joint.kind, parent, child, joint.origin
        )
        ET.SubElement(element, "axis", xyz=_numbers(joint.axis))
        ET.SubElement(
            element,
            "limit",
            lower=repr(float(joint.lower)),
            upper=repr(float(joint.upper)),
            effort="0",
            velocity="0",
        )
        parent = child
    for tool, origin in chain.tools.items():
        _joint(robot, f"{prefix}_{tool}_joint", "fixed", parent, f"{prefix}_{tool}", origin)
    return parent


def urdf_text(description: Description) -> str:
    """The description as URDF text; links are named SIDE_JOINT and SIDE_TOOL, joints
    SIDE_JOINT_joint ("right_elbow_joint"), the head's head_pan and head_tilt."""
    robot = ET.Element("robot", name=description.name)
    ET.SubElement(robot, "link", name=BASE_LINK)
    for side, arm in description.arms.items():
        _chain(robot, side, arm.chain)
    if description.head is not None:
        _chain(robot, "head", description.head)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def joint_order(description: Description) -> list[str]:
    """The URDF's moving joints in the order urdf_text writes them."""
    names = [
        f"{side}_{j.name}_joint" for side, arm in description.arms.items() for j in arm.chain.joints
    ]
    if description.head is not None:
        names += [f"head_{j.name}_joint" for j in description.head.joints]
    return names


__all__ = ["BASE_LINK", "joint_order", "urdf_text"]
