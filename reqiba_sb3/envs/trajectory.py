"""UAV trajectories: a straight centred line, optionally with random +-30 degree turns.

Units: metres, seconds, radians.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from reqiba_sb3.config import ReqibaConfig

TURN_ANGLE_RAD = np.deg2rad(30.0)


def sample_trajectory(
    config: ReqibaConfig, rng: np.random.Generator
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Positions (T, 2) (m) and headings (T,) (rad) of one episode.

    The straight path is ``y_t = (t - (T-1)/2) * v * step_s * (cos theta, sin theta)``; theta is 0
    with ``fixed_heading`` and U[0, 2*pi) otherwise. With ``turn_probability`` q the start point is
    the same and, before each move t-1 -> t, the heading turns by +30 or -30 degrees with
    probability q. ``headings[t]`` is the direction of the move into ``y_t`` (``headings[0]`` is
    the initial heading). The random draws are the same whatever q is, so only the turns differ.
    """
    steps = config.episode_steps
    theta = rng.uniform(0.0, 2.0 * np.pi)
    if config.fixed_heading:
        theta = 0.0
    turn_u = rng.random(max(steps - 1, 0))
    turn_sign = np.where(rng.random(max(steps - 1, 0)) < 0.5, -1.0, 1.0)
    stride = config.uav_speed_mps * config.step_s
    turns = turn_u < config.turn_probability
    headings = theta + np.concatenate([[0.0], np.cumsum(np.where(turns, turn_sign * TURN_ANGLE_RAD, 0.0))])
    if not np.any(turns):
        t = np.arange(steps) - (steps - 1) / 2.0
        positions = np.stack([t * stride * np.cos(theta), t * stride * np.sin(theta)], axis=1)
        return positions, headings
    start = -(steps - 1) / 2.0 * stride * np.array([np.cos(theta), np.sin(theta)])
    moves = stride * np.stack([np.cos(headings[1:]), np.sin(headings[1:])], axis=1)
    positions = start + np.concatenate([np.zeros((1, 2)), np.cumsum(moves, axis=0)])
    return positions, headings
