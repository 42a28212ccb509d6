"""The followers' flights: start in a disc around the leader's start, the leader's heading, turns (ours).

The leader flies ``Reqiba-v0``'s trajectory (:func:`reqiba_sb3.envs.trajectory.sample_trajectory`). Follower i
starts at ``leader_start + r_i (cos a_i, sin a_i)``, ``r_i = spread * sqrt(U)``, ``a_i = 2 pi U'`` (uniform in the
disc of radius ``formation_spread_m``) and heads like the leader. With ``turns="formation"`` it keeps its offset
from the leader all episode (the formation turns as one); with ``turns="per_uav"`` it draws its own +-30 deg
turns (probability ``turn_probability`` before each move, the same rule as the leader's). Units: m, rad.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs.trajectory import TURN_ANGLE_RAD

FloatArray = NDArray[np.float64]


def follower_offset(spread_m: float, rng: np.random.Generator) -> FloatArray:
    """A follower's start relative to the leader's, uniform in the disc of radius ``spread_m``, shape (2,) (m).

    Draws ``U`` then ``U'`` from ``rng``.

    :param spread_m: the disc's radius (m).
    :param rng: the episode's generator.
    """
    r = spread_m * np.sqrt(rng.random())
    a = 2.0 * np.pi * rng.random()
    return np.array([r * np.cos(a), r * np.sin(a)])


def follower_flight(
    config: ReqibaConfig,
    leader_xy: FloatArray,
    leader_headings: FloatArray,
    offset: FloatArray,
    own_turns: bool,
    rng: np.random.Generator,
) -> tuple[FloatArray, FloatArray]:
    """A follower's positions (T, 2) (m) and headings (T,) (rad).

    :param config: the scenario (speed, step, turn probability).
    :param leader_xy: the leader's positions, shape (T, 2) (m).
    :param leader_headings: the leader's headings, shape (T,) (rad).
    :param offset: the follower's start relative to the leader's, shape (2,) (m).
    :param own_turns: False: the leader's path shifted by ``offset``; True: its own turns, drawn from ``rng``
        as the leader's are (T-1 uniforms for the turns, then T-1 for their signs).
    :param rng: the episode's generator (used only with ``own_turns``).
    """
    if not own_turns:
        return leader_xy + offset, np.array(leader_headings)
    steps = leader_xy.shape[0]
    turn_u = rng.random(max(steps - 1, 0))
    turn_sign = np.where(rng.random(max(steps - 1, 0)) < 0.5, -1.0, 1.0)
    turns = turn_u < config.turn_probability
    theta = float(leader_headings[0])
    headings = theta + np.concatenate([[0.0], np.cumsum(np.where(turns, turn_sign * TURN_ANGLE_RAD, 0.0))])
    stride = config.uav_speed_mps * config.step_s
    moves = stride * np.stack([np.cos(headings[1:]), np.sin(headings[1:])], axis=1)
    positions = leader_xy[0] + offset + np.concatenate([np.zeros((1, 2)), np.cumsum(moves, axis=0)])
    return positions, headings
