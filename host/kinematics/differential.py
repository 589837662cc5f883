"""Damped least squares: joint steps from a task-space error that stay bounded where the
Jacobian loses rank (the stretched elbow, the wrist's pitch at +-90 deg).

The damping grows only near a singularity: lambda^2 = (1 - (s_min / s_band)^2) lambda_max^2
while the smallest singular value s_min is inside the band, 0 outside it, so away from the
singularities a step is the exact least-squares one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .description import Chain
from .transforms import Array, pose_error

SIGMA_BAND = 0.04  # smallest singular value (m/rad or 1) below which damping starts
DAMPING_MAX = 0.04  # lambda at a singularity


def damping(jacobian: Array, band: float = SIGMA_BAND, damping_max: float = DAMPING_MAX) -> float:
    """The damping factor lambda for this Jacobian (0 away from singularities)."""
    sigma_min = float(np.linalg.svd(jacobian, compute_uv=False)[-1])
    if sigma_min >= band:
        return 0.0
    return float(damping_max * np.sqrt(1.0 - (sigma_min / band) ** 2))


def dls_step(jacobian: Array, error: Array, lam: float | None = None) -> Array:
    """dq = J^T (J J^T + lambda^2 I)^-1 e (lambda from `damping` unless given)."""
    lam = damping(jacobian) if lam is None else lam
    rows = jacobian.shape[0]
    return jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + lam**2 * np.eye(rows), error)


@dataclass(frozen=True)
class DlsResult:
    q: Array
    position_error: float  # m
    angle_error: float  # rad
    iterations: int


def dls_track(
    chain: Chain,
    target: Array,
    q0: Array,
    *,
    tool: str | None = None,
    iterations: int = 20,
    tolerance: float = 1e-7,
) -> DlsResult:
    """Damped least-squares iterations from `q0` towards `target`, clamped to the limits:
    the closest the arm gets, without jumps, when the closed form's nearest solution is far
    from `q0` or there is none."""
    q = np.clip(np.asarray(q0, dtype=float), chain.lower, chain.upper)
    error = pose_error(target, chain.fk(q, tool))
    done = 0
    for done in range(1, iterations + 1):  # noqa: B007 - the count is reported
        if np.linalg.norm(error) < tolerance:
            break
        q = np.clip(q + dls_step(chain.jacobian(q, tool), error), chain.lower, chain.upper)
        error = pose_error(target, chain.fk(q, tool))
    return DlsResult(q, float(np.linalg.norm(error[:3])), float(np.linalg.norm(error[3:])), done)
