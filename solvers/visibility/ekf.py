"""EKF for joint robot localisation and target tracking (4.95)-(4.106).

The state is the 7-dimensional joint state of :mod:`sensorplan.models.tracking`.
Prediction (4.105)-(4.106) uses the odometry reading as the control input and
``B_r Q_r B_r^T`` as robot process noise (see docs/deviations.md, (4.101)); the update
(4.100)-(4.104) stacks whichever range-bearing measurements are available this
step (target and/or landmarks: the set changes with visibility), wraps the
bearing innovations to (-pi, pi] (:func:`sensorplan.models.angles.wrap_angle`) and updates the covariance in Joseph form,
``P = (I - K H) P (I - K H)^T + K R K^T``, which stays symmetric positive
definite where the print's (4.104) need not. Every Jacobian (``Phi`` (4.98),
``B_r``, ``H`` replacing the wrong (4.107)) is CasADi AD of the models.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import block_diag

from sensorplan.models.angles import wrap_angle
from sensorplan.models.tracking import (
    NQ, TARGET, TrackingParameters, joint_motion, landmark_measurement, target_measurement,
    target_noise)


@dataclass(frozen=True)
class Belief:
    """Gaussian belief ``N(mean, cov)`` over the joint state, shapes (7,), (7, 7)."""

    mean: np.ndarray
    cov: np.ndarray


def predict(belief: Belief, odometry: np.ndarray, params: TrackingParameters) -> Belief:
    """Prior ``q(k+1|k)``, ``P(k+1|k)`` (4.105)-(4.106) from the odometry reading ``z_r`` (2,)."""
    q_next, phi, b = joint_motion(params.dt)(belief.mean, odometry)
    phi, b = np.asarray(phi), np.asarray(b)
    process = b @ params.Q_r @ b.T
    process[TARGET, TARGET] += target_noise(params.dt, params.sigma)
    cov = phi @ belief.cov @ phi.T + process
    return Belief(np.asarray(q_next).ravel(), 0.5 * (cov + cov.T))


def measurement_model(mean: np.ndarray, target_seen: bool, landmarks: np.ndarray):
    """Predicted measurement (m,), Jacobian H (m x 7) for the available measurement set."""
    z_parts, h_parts = [], []
    if target_seen:
        z, h = target_measurement()(mean)
        z_parts.append(np.asarray(z).ravel())
        h_parts.append(np.asarray(h))
    for landmark in landmarks:
        z, h = landmark_measurement()(mean, landmark)
        z_parts.append(np.asarray(z).ravel())
        h_parts.append(np.asarray(h))
    if not z_parts:
        return np.zeros(0), np.zeros((0, NQ))
    return np.concatenate(z_parts), np.vstack(h_parts)


def update(belief: Belief, z_target, z_landmarks: np.ndarray, landmarks: np.ndarray,
           params: TrackingParameters) -> Belief:
    """Posterior (4.100)-(4.104) in Joseph form.

    Parameters
    ----------
    z_target : ndarray (2,) or None
        Target range-bearing (2.14), ``None`` when the target is not in the FOV.
    z_landmarks : ndarray (n, 2)
        Range-bearing of the landmarks seen this step (2.15).
    landmarks : ndarray (n, 2)
        Their known positions.
    """
    seen = z_target is not None
    z_pred, h = measurement_model(belief.mean, seen, landmarks)
    if z_pred.size == 0:
        return belief
    parts = ([np.ravel(z_target)] if seen else []) + [np.ravel(z_landmarks)]
    z = np.concatenate(parts).astype(float)
    innovation = z - z_pred
    innovation[1::2] = wrap_angle(innovation[1::2])
    r = block_diag(*([params.R_t] * (z.size // 2)))
    s = h @ belief.cov @ h.T + r
    gain = np.linalg.solve(s, h @ belief.cov).T
    mean = belief.mean + gain @ innovation
    mean[2] = float(wrap_angle(mean[2]))
    i_kh = np.eye(NQ) - gain @ h
    cov = i_kh @ belief.cov @ i_kh.T + gain @ r @ gain.T
    return Belief(mean, 0.5 * (cov + cov.T))


def nees(truth: np.ndarray, belief: Belief) -> float:
    """Normalised estimation error squared ``e^T P^{-1} e`` (heading error wrapped)."""
    error = np.asarray(truth, float) - belief.mean
    error[2] = float(wrap_angle(error[2]))
    return float(error @ np.linalg.solve(belief.cov, error))
