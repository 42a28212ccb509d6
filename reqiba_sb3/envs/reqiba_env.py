"""The ``Reqiba-v0`` Gymnasium environment (paper Sections III-IV; docs/model.md)."""

from __future__ import annotations

import math
import operator
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs.limits import check_channel_limits
from reqiba_sb3.envs.metrics import episode_summary
from reqiba_sb3.envs.observations import (
    LOOKAHEAD_KEY,
    POWER_FLOOR_DBM,
    EpisodeObservations,
    StepCandidates,
    distance_bound_m,
    power_bound_dbm,
)
from reqiba_sb3.envs.rendering import ScenarioRenderer
from reqiba_sb3.envs.scenario import Scenario
from reqiba_sb3.ipnn.inference import check_scenario_weights

#: ``info`` key holding the episode summary on the last step.
EPISODE_INFO_KEY = "reqiba_episode"
#: Upper bound of the look-ahead rates (bit/s/Hz): log2 of float64's largest finite number.
LOOKAHEAD_RATE_BOUND = 1024.0


class ReqibaEnv(gym.Env[dict[str, np.ndarray], np.int64]):
    """A UAV flying over a city picks, every step, the base station (BS) to associate with.

    The world of each episode (paper Section III) is a Poisson field of BSs at height
    ``bs_height_m``, an ITU-R P.1410 building grid with Rayleigh heights, and a UAV flying a
    straight (optionally randomly turning) line at ``uav_height_m``. The UAV senses every BS with an
    omni antenna and communicates through a steerable directional antenna pointed at its serving
    BS; only the BSs in the illuminated ring sector interfere.

    **Action space** ``Discrete(zeta)``: the candidate slot to associate with for this step. The
    candidates follow ``candidate_rule``:

    - ``"paper"`` (default): slots ``0..zeta/2-1`` are the zeta/2 closest BSs (by horizontal
      distance, closest first), slots ``zeta/2..zeta-1`` the zeta/2 strongest by omni received
      power (strongest first). A BS can fill a slot in both halves (duplicates kept, as in the paper).
    - ``"predicted_sinr"`` (ours; docs/model.md §11): the zeta BSs with the highest directional SINR
      predicted with the IPNN (``ipnn_weights``), best first, no duplicates; the serving BS always
      keeps a slot: when it is not among them it takes the last one.
    - ``"lookahead"`` (ours, docs/lookahead.md; needs ``lookahead_steps >= 1``): the zeta BSs with the
      highest predicted value of the best ``lookahead_steps``-step plan that switches to them now
      (over the look-ahead rates below), best first, no duplicates; the serving BS keeps a slot likewise.

    **Observation space** ``Dict`` of float32 arrays:

    ============================  ============  ===========================================================
    key                           shape         meaning
    ============================  ============  ===========================================================
    ``height_m``                  (1,)          UAV height gamma (m)
    ``signal_power_dbm``          (zeta,)       omni received power of each slot's BS (dBm, floor -250)
    ``serving``                   (zeta,)       1 where the slot's BS is the current association
    ``candidate_distance_m``      (zeta,)       horizontal distance of each slot's BS (m)
    ``candidate_los``             (zeta,)       1 where the slot's BS has line of sight
    ``interferer_distance_m``     (zeta, xi)    row i: horizontal distances of the xi closest BSs in the
                                                sector illuminated when pointing at slot i (closest first)
    ``interferer_los``            (zeta, xi)    line of sight of those interferers
    ``interferer_mask``           (zeta, xi)    1 on real entries, 0 on empty ones (distance and LoS 0)
    ``final_step``                (1,)          1 on the last decision of the episode
    ``candidate_lookahead_rate``  (zeta, K)     only with ``lookahead_steps`` K > 0 (ours, docs/lookahead.md):
                                                IPNN-predicted rate log2(1 + SINR) of each slot's BS at the
                                                current position (k = 0) and at the next K-1 positions
                                                extrapolated along the current velocity (bit/s/Hz, <= 1024; 0 past
                                                the episode's end); computed from the UAV's past only
    ============================  ============  ===========================================================

    **Reward**: ``log2(1 + SINR)`` of the chosen link (bit/s/Hz), times ``handover_penalty`` when
    the chosen BS differs from the previous association (a handover). With ``fading="nakagami"``
    (the paper's Appendix) the SINR of every link at every step is faded by independent Gamma(m, 1/m)
    power gains drawn at reset (:mod:`reqiba_sb3.envs.fading`): the reward and the ``info`` SINRs are
    the faded ones, the observations stay fade-free.

    **Episode**: ``episode_steps`` decisions; ``terminated=True`` after the last one (the final-step
    flag is in the state); never truncated. The observation returned with ``terminated`` repeats
    the last decision's candidates with the updated association.

    **Info** (every step): ``bs_id``, ``handover``, ``sinr_db`` and ``rate`` (log2(1 + SINR),
    bit/s/Hz, without the handover penalty: the reward is ``rate`` or ``tau * rate``) of the link
    just chosen, ``step`` (the index of the next decision), and for the candidates of the returned
    observation: ``candidate_bs``, ``candidate_sinr`` (true directional SINR, linear),
    ``candidate_distance_m`` and ``candidate_omni_sinr`` (linear), and under
    ``candidate_rule="predicted_sinr"`` or ``"lookahead"`` ``candidate_predicted_sinr`` (linear). On the
    last step ``info["reqiba_episode"]`` holds the episode summary
    (:func:`reqiba_sb3.envs.metrics.episode_summary`: throughput, rate, handovers, handover rate per
    minute, mean SINR in dB, steps, the same for closest-BS association, normalised throughput).

    ``reset(options={"scenario": scenario})`` runs an episode on a given :class:`Scenario` (its
    config must equal the env's). ``env.unwrapped.scenario`` is the current episode's world.

    :param config: the scenario configuration; alternatively pass its fields as keyword arguments
        (e.g. ``gymnasium.make("Reqiba-v0", uav_height_m=50)``), not both.
    :param render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 4}  # noqa: RUF012
    action_space: spaces.Discrete
    # ignore: gymnasium types spaces.Dict as a Space of dict[str, Space], not of the dicts of arrays it samples
    observation_space: spaces.Dict  # type: ignore[assignment]

    def __init__(self, config: ReqibaConfig | None = None, render_mode: str | None = None, **kwargs: Any) -> None:
        if config is not None and kwargs:
            raise ReqibaValueError(f"pass either config or config fields, not both (got fields {sorted(kwargs)})")
        if config is None:
            config = ReqibaConfig.from_dict(kwargs)
        elif not isinstance(config, ReqibaConfig):
            config = ReqibaConfig.from_dict(dict(config))
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ReqibaValueError(
                f"render_mode={render_mode!r} is not supported: allowed {self.metadata['render_modes']} or None"
            )
        check_channel_limits(config)
        check_scenario_weights(config)
        self.config = config
        self.render_mode = render_mode
        self.action_space = spaces.Discrete(config.n_candidates)
        self.observation_space = _observation_space(config)
        self.scenario: Scenario | None = None
        self._t = 0
        self._done = True
        self._serving = -1
        self._initial_bs = -1
        self._renderer: Any = None
        self._episode: EpisodeObservations | None = None
        self._current: StepCandidates | None = None  # candidates of the next decision (or the last one)
        self._sinr = np.zeros(0)  # SINR of the link chosen at each step of the episode (linear)
        self._handover = np.zeros(0, dtype=bool)  # handover flag of each step

    # ------------------------------------------------------------------ Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        scenario = options.pop("scenario", None)
        if options:
            raise ReqibaValueError(f"unknown reset option(s) {sorted(options)}: allowed ['scenario']")
        if scenario is None:
            scenario = Scenario.generate(self.config, self.np_random)
        elif not isinstance(scenario, Scenario) or scenario.config != self.config:
            raise ReqibaValueError("options['scenario'] must be a Scenario built with this env's config")
        self.scenario = scenario
        self._episode = EpisodeObservations.build(scenario)
        mode = self.config.initial_association
        if mode == "random":
            self._initial_bs = int(scenario.candidate_ids[0, self.np_random.integers(self.config.n_candidates)])
        elif mode == "closest":
            self._initial_bs = int(scenario.closest_ids[0])
        else:
            self._initial_bs = int(scenario.power_order[0, 0])
        self._serving = self._initial_bs
        self._t = 0
        self._done = False
        self._sinr = np.zeros(self.config.episode_steps)
        self._handover = np.zeros(self.config.episode_steps, dtype=bool)
        self._current = self._episode.step(0, self._serving)
        if self.render_mode == "human":
            self.render()
        return self._current.observation, dict(self._current.info)

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if self._done:
            raise RuntimeError("step() called on a finished episode (or before reset()): call reset() first")
        slot = self._slot(action)
        t = self._t
        current, episode, scenario = self._current, self._episode, self.scenario
        assert current is not None and episode is not None and scenario is not None  # reset() set them (not _done)
        bs = int(current.ids[slot])
        handover = bs != self._serving
        sinr = float(current.info["candidate_sinr"][slot])
        rate = math.log2(1.0 + sinr)  # channel.rate, on a Python float
        sinr_db = 10.0 * math.log10(sinr) if sinr > 0 else -math.inf
        reward = rate * (self.config.handover_penalty if handover else 1.0)
        self._serving = bs
        self._sinr[t], self._handover[t] = sinr, handover
        self._t = t + 1
        terminated = self._t >= self.config.episode_steps
        self._current = current = episode.step(t if terminated else self._t, self._serving)
        info = dict(current.info)
        info.update(
            bs_id=bs,
            handover=bool(handover),
            sinr_db=sinr_db,
            rate=rate,
            step=self._t,
        )
        if terminated:
            self._done = True
            info[EPISODE_INFO_KEY] = episode_summary(scenario, self._sinr, self._handover, self._initial_bs)
        if self.render_mode == "human":
            self.render()
        return current.observation, float(reward), terminated, False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None: pass render_mode='rgb_array' or 'human'")
            return None
        if self.scenario is None:
            raise RuntimeError("render() called before reset()")

        if self._renderer is None:
            self._renderer = ScenarioRenderer(human=self.render_mode == "human")
        step = min(self._t, self.config.episode_steps - 1)
        frame = self._renderer.draw(self.scenario, step, self._serving)
        return frame if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ properties
    @property
    def t(self) -> int:
        """Index of the next decision (0..T; T once the episode has ended)."""
        return self._t

    @property
    def serving_bs(self) -> int:
        """Id of the current association (the initial one before the first step)."""
        return self._serving

    def episode_batch(self) -> dict[str, np.ndarray]:
        """The association-independent observation arrays of every decision of the current episode:
        every observation key but ``serving``, float32 with a leading axis T
        (:meth:`~reqiba_sb3.envs.observations.EpisodeObservations.batch`; not copies, do not modify).

        Row t equals the observation of decision t (without ``serving``) whenever its candidates include
        the current association (always under the paper rule; under ``"predicted_sinr"`` and
        ``"lookahead"`` the serving slot may differ). It is for computing functions of the observations
        one episode at a time (:class:`~reqiba_sb3.DoubleDQN` runs its frozen IPNN stage on it once per
        episode and uses a row only when an equal observation arrives); an agent reading rows ahead of
        its decision would see the future.

        :raises RuntimeError: before the first ``reset()``.
        """
        if self._episode is None:
            raise RuntimeError("episode_batch() called before reset()")
        return self._episode.batch()

    @property
    def initial_bs(self) -> int:
        """Id of the association before the first decision of this episode."""
        return self._initial_bs

    # ------------------------------------------------------------------ internals
    def _slot(self, action: Any) -> int:
        return checked_slot(action, self.config.n_candidates)


#: Action types taken as they are when in range (``bool`` is not among them: it is rejected below).
_PLAIN_INTEGERS = frozenset({int, np.int64, np.int32, np.intp})


def checked_slot(action: Any, n_candidates: int, name: str = "action") -> int:
    """``action`` as a candidate slot in 0..n_candidates-1 (the one action check of ``Reqiba-v0`` and the fleet).

    :param action: an integer (plain, NumPy scalar or one-element integer array).
    :param n_candidates: zeta, the number of slots.
    :param name: how the messages name the action (e.g. ``"action of uav_0"``).
    :raises ReqibaValueError: not an integer (``bool`` included), or out of range.
    """
    if type(action) in _PLAIN_INTEGERS and 0 <= action < n_candidates:
        return int(action)  # what SB3's vectorised envs pass (NumPy integer scalars), and plain ints
    a = action
    if isinstance(a, np.ndarray) and a.size == 1 and np.issubdtype(a.dtype, np.integer):
        a = a.reshape(()).item()
    if isinstance(a, bool | np.bool_):
        raise ReqibaValueError(f"{name}={action!r} is invalid: expected an integer slot in 0..{n_candidates - 1}")
    try:
        slot = operator.index(a)
    except TypeError:
        raise ReqibaValueError(
            f"{name}={action!r} is invalid: expected an integer slot in 0..{n_candidates - 1}"
        ) from None
    if not 0 <= slot < n_candidates:
        raise ReqibaValueError(f"{name}={slot} is out of range: allowed 0..{n_candidates - 1}")
    return slot


def _observation_space(cfg: ReqibaConfig) -> spaces.Dict:
    z, xi = cfg.n_candidates, cfg.n_interferers
    max_dist = distance_bound_m(cfg)

    def box(low: float, high: float, shape: tuple[int, ...]) -> spaces.Box:
        return spaces.Box(low=low, high=high, shape=shape, dtype=np.float32)

    # Rates of IPNN-predicted powers: no physical bound holds for a network's output, but every finite
    # float64 SINR is below 2**1024, so its rate log2(1 + SINR) is at most 1024 bit/s/Hz (ours). A finite
    # bound also keeps the Q-values of a sampled observation finite (the model files' load probe).
    steps = cfg.lookahead_steps
    lookahead = {LOOKAHEAD_KEY: box(0.0, LOOKAHEAD_RATE_BOUND, (z, steps))} if steps > 0 else {}
    return spaces.Dict(
        {
            "height_m": box(0.0, max(1e4, cfg.uav_height_m), (1,)),
            "signal_power_dbm": box(POWER_FLOOR_DBM, power_bound_dbm(cfg), (z,)),
            "serving": box(0.0, 1.0, (z,)),
            "candidate_distance_m": box(0.0, max_dist, (z,)),
            "candidate_los": box(0.0, 1.0, (z,)),
            "interferer_distance_m": box(0.0, max_dist, (z, xi)),
            "interferer_los": box(0.0, 1.0, (z, xi)),
            "interferer_mask": box(0.0, 1.0, (z, xi)),
            "final_step": box(0.0, 1.0, (1,)),
            **lookahead,
        }
    )
