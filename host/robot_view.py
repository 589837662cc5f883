"""A picture of the robot's state from forward kinematics: each arm's chain (lift
carriage, shoulder, elbow, wrist, tool point) and the head, seen from above and from the
side, as a PNG (matplotlib, headless Agg backend). `aha robot view` draws it."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt
import numpy as np

from .kinematics import Chain, Description

VIEWS = (("from above", 0, 1, "x forward (m)", "y left (m)"),
         ("from the side", 0, 2, "x forward (m)", "z up (m)"))


def chain_points(chain: Chain, q: np.ndarray, tool: str | None = None) -> np.ndarray:
    """The base origin, each joint's origin and the tool point (N, 3), at q."""
    points = [np.zeros(3)] + [frame[:3, 3] for frame in chain.frames(q)]
    if chain.tools or tool:
        points.append(chain.fk(q, tool)[:3, 3])
    return np.array(points)


def draw(description: Description, joints: Mapping[str, float], out: str | Path) -> Path:
    """The arms and head of `description` at `joints` (robot names, rad and m; a joint not
    given is drawn at zero) into the PNG `out`."""
    chains = [(side, arm.chain) for side, arm in description.arms.items()]
    if description.head is not None:
        chains.append(("head", description.head))
    figure, axes = plt.subplots(1, 2, figsize=(11, 5))
    for (title, i, j, x_label, y_label), ax in zip(VIEWS, axes, strict=True):
        for part, chain in chains:
            q = np.array([joints.get(f"{part}.{n}", 0.0) for n in chain.names])
            points = chain_points(chain, q)
            ax.plot(points[:, i], points[:, j], "o-", label=part)
            ax.plot(points[-1, i], points[-1, j], "k*", markersize=10)
        ax.set_title(title)
        ax.set_xlabel(x_label)
        ax.set_ylabel(y_label)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best")
    figure.suptitle("robot state from forward kinematics "
                    "(stars: the tool points, the head's pan-tilt point)")
    figure.tight_layout()
    path = Path(out)
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path
