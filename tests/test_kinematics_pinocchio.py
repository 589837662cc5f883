"""Forward kinematics checked against pinocchio, an independent implementation, on the
URDF our code writes from the robot description (every arm, every tool, the head)."""

from __future__ import annotations

import numpy as np
import pytest
from aharobot.kinematics import load
from aharobot.kinematics.urdf import joint_order, urdf_text
from hypothesis import given, settings
from hypothesis import strategies as st
from test_kinematics import CI

pin = pytest.importorskip("pinocchio")

DESCRIPTION = load()
MODEL = pin.buildModelFromXML(urdf_text(DESCRIPTION))
CHAINS = {side: arm.chain for side, arm in DESCRIPTION.arms.items()}
CHAINS["head"] = DESCRIPTION.head


def test_the_urdf_has_every_moving_joint_of_the_description() -> None:
    assert sorted(MODEL.names[1:]) == sorted(joint_order(DESCRIPTION))
    for chain_name, chain in CHAINS.items():
        for joint in chain.joints:
            index = MODEL.getJointId(f"{chain_name}_{joint.name}_joint")
            q_index = MODEL.idx_qs[index]
            assert MODEL.lowerPositionLimit[q_index] == pytest.approx(joint.lower)
            assert MODEL.upperPositionLimit[q_index] == pytest.approx(joint.upper)


@st.composite
def chain_states(draw, name: str) -> np.ndarray:
    return np.array([draw(st.floats(j.lower, j.upper)) for j in CHAINS[name].joints])


@settings(CI)
@given(st.sampled_from(sorted(CHAINS)), st.data())
def test_fk_equals_pinocchio(name, data) -> None:
    chain = CHAINS[name]
    q = data.draw(chain_states(name))
    model_q = pin.neutral(MODEL)
    for joint, value in zip(chain.joints, q, strict=True):
        model_q[MODEL.idx_qs[MODEL.getJointId(f"{name}_{joint.name}_joint")]] = value
    model_data = MODEL.createData()
    pin.framesForwardKinematics(MODEL, model_data, model_q)
    last = f"{name}_{chain.joints[-1].name}"
    frames = {last: chain.frames(q)[-1] @ chain.joints[-1].motion(q[-1])}
    frames |= {f"{name}_{tool}": chain.fk(q, tool) for tool in chain.tools}
    for frame, expected in frames.items():
        actual = model_data.oMf[MODEL.getFrameId(frame)].homogeneous
        np.testing.assert_allclose(actual, expected, atol=1e-9)
