"""Hyperparameter presets of :class:`reqiba_sb3.DoubleDQN` for ``Reqiba-v0``, and whose each choice is.

``paper`` follows the paper where it says something (Table II, Table I and Algorithm 1), the
authors' published code where the paper's Algorithm 1 and that code differ, and is ours where
both are silent. ``fast`` is ours. ``authors`` follows the authors' published code (``REQIBAEvaluation.R`` of
their public repository, docs/reproduction/authors_code.md) wherever it can be set here, including
their Q-network and state scaling (its :attr:`Preset.policy_kwargs`). ``lookahead`` (ours,
docs/lookahead.md) trains the look-ahead agent: beyond the paper, its settings were chosen on
declared validation seeds. Episode counts assume one env.

Every preset is one frozen :class:`Preset` in one table, :data:`PRESETS`; the zoo file of a preset
(``reqiba_sb3/zoo_configs/double_dqn.yml`` for ``paper``, ...: :attr:`Preset.zoo_file`) holds the same values, which a
test checks (:meth:`Preset.zoo_entry`). A preset may carry scenario fields (:attr:`Preset.scenario`):
``reqiba train --preset NAME`` starts from them, and the settings file's ``env``, ``--env`` and the field
flags override them.

=============  ============================================  ==========================================
preset         scenario fields                               hyperparameters
=============  ============================================  ==========================================
``paper``      none (the paper's Table I defaults)           the table below (paper / authors' code)
``fast``       none                                          ``fast`` (ours)
``authors``    none                                          the authors' published code (below)
``lookahead``  ``lookahead_steps=8``,                        ``fast`` with ``gamma=0.8``, chosen on
               ``candidate_rule="lookahead"``                validation seeds (ours)
=============  ============================================  ==========================================

=============================  ==========================  =============================================
setting                        ``paper`` preset            whose
=============================  ==========================  =============================================
discount ``gamma``             0.1                         paper, Table II
replay ``buffer_size``         10 000                      paper, Table II
``batch_size``                 2048                        paper, Table II
``learning_starts``            2048                        paper, Algorithm 1 (train once the replay
                                                           holds one batch)
``train_freq``,                1, 1                        paper, Algorithm 1 (one training step per
``gradient_steps``                                         env step)
epsilon 1 -> 0.001, x0.995     per finished episode        the values are Table II's; the per-episode
(``exploration_*``)                                        decay is the authors' published code
                                                           (Algorithm 1 decays epsilon every *step*)
target update                  every 5 episodes            the authors' published code (Algorithm 1
(``target_update_episodes``)                               copies the online net at the end of every
                                                           episode)
Double-DQN targets             online net picks the next   van Hasselt et al. (2016); Algorithm 1 has
(``double_q``)                 action, target net scores   the roles the other way round (the target
                                                           net picks, the evaluation net scores)
``learning_rate``              1e-3 (Adam)                 ours: Keras' Adam default; the paper gives
                                                           no learning rate
episodes                       2000                        paper, Table I (MC trials)
loss, gradient clipping,       Huber, 10, hard copy        Stable-Baselines3's DQN defaults
``tau``
=============================  ==========================  =============================================

The ``authors`` preset, where it differs from ``paper`` (every value from ``REQIBAEvaluation.R``):

=============================  ==========================  =============================================
setting                        ``authors`` preset          their code / what differs here
=============================  ==========================  =============================================
``learning_starts``            10 000                      ``MIN_REPLAY_MEMORY_SIZE = 10000``
``gradient_steps``             20                          ``fit(X, Y, batch_size = MINIBATCH_SIZE,
                                                           epochs = 20)``: 20 Adam steps per env step on
                                                           *one* minibatch with its targets computed
                                                           once; SB3 draws a new minibatch (and targets)
                                                           for each of the 20 steps
``loss``                       "mse"                       ``compile(loss = 'mse')`` (their MSE is over
                                                           all zeta outputs, the untaken actions' targets
                                                           being the network's own values: at the first
                                                           fit 1/zeta of the taken action's squared
                                                           error; here the taken action's error only)
episodes                       1000                        ``MCtrials = 1000``
Q-network                      ``architecture="authors"``  ``inputNum = 3*BScand+2`` linear units per
                                                           layer, ReLU on both output heads
state scaling                  ``scaling="authors"``       ``normaliseData`` (powers log10(W)/10, noise
                                                           added to the interference, height / 300 m)
=============================  ==========================  =============================================

Not in the preset: their reward scale (``RBbeamwidth * load / 1e6 = 0.18`` times log2(1 + SINR); the
env offers no reward scale, so rewards and Q-values here are 1/0.18 = 5.6 times theirs), and their
episode of 99 decisions along one fixed axis, which is the scenario's (``--env episode_steps=99
fixed_heading=true``: :data:`AUTHORS_SCENARIO`), not the algorithm's. Gradient clipping (SB3's 10) is
kept (Keras clips nothing).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import CandidateRule


@dataclass(frozen=True)
class Preset:
    """One hyperparameter preset: what ``train(preset_name=name)`` and ``reqiba train --preset NAME`` use.

    Read-only: its mappings cannot be changed; the methods return copies.

    :param name: the preset's name.
    :param episodes: training episodes (one env).
    :param hyperparams: :class:`~reqiba_sb3.algorithms.DoubleDQN` keyword arguments.
    :param seconds_per_episode: measured training time (s) per episode of 100 decisions, REQIBA on the default
        scenario, one torch thread, on this project's 2-core machine (ours; docs/training.md "Time per training
        seed"). Used only for the estimate ``reqiba train`` prints before it starts.
    :param scenario: the ``ReqibaConfig`` fields it sets (flags and settings files override them).
    :param policy_kwargs: ``ReqibaPolicy`` keyword arguments it sets (merged under the caller's).
    :param zoo_file: the rl-zoo3 file under ``reqiba_sb3/zoo_configs/`` that holds the same values, or None.
    """

    name: str
    episodes: int
    hyperparams: Mapping[str, Any]
    seconds_per_episode: float
    scenario: Mapping[str, Any] = field(default_factory=dict)
    policy_kwargs: Mapping[str, Any] = field(default_factory=dict)
    zoo_file: str | None = None

    def __post_init__(self) -> None:
        for name in ("hyperparams", "scenario", "policy_kwargs"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    def hyperparams_with(self, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """The preset's DoubleDQN keyword arguments with ``overrides`` on top (a copy, not checked)."""
        return {**self.hyperparams, **(overrides or {})}

    def scenario_fields(self) -> dict[str, Any]:
        """The ``ReqibaConfig`` fields the preset sets (a copy; empty for most presets)."""
        return dict(self.scenario)

    def policy_kwargs_with(self, given: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """The preset's policy kwargs with ``given`` on top, ``features_extractor_kwargs`` merged key by key
        (a copy, not checked)."""
        ours = _thawed(self.policy_kwargs)
        given = dict(given or {})
        out = {**ours, **given}
        extractor = {**ours.get("features_extractor_kwargs", {}), **(given.get("features_extractor_kwargs") or {})}
        if extractor:
            out["features_extractor_kwargs"] = extractor
        return out

    def estimated_seconds(self, episodes: int, episode_steps: int = 100) -> float:
        """Estimated training time (s) of ``episodes`` episodes of ``episode_steps`` decisions:
        :attr:`seconds_per_episode` scaled by the episode length (a machine as fast as ours; a busy one takes
        longer).

        :param episodes: training episodes.
        :param episode_steps: decisions per episode (the scenario's ``episode_steps``).
        """
        return self.seconds_per_episode * episodes * episode_steps / 100

    def zoo_entry(self, episode_steps: int) -> dict[str, Any]:
        """What the ``Reqiba-v0`` entry of :attr:`zoo_file` sets besides its ``policy`` and ``callback``:
        ``env_kwargs`` (the scenario fields, if any), ``n_timesteps`` and the hyperparameters.

        :param episode_steps: decisions per episode of the scenario (``ReqibaConfig.episode_steps``).
        """
        env = {"env_kwargs": self.scenario_fields()} if self.scenario else {}
        return {**env, "n_timesteps": self.episodes * episode_steps, **self.hyperparams}


def _frozen(values: Mapping[str, Any]) -> Mapping[str, Any]:
    """A read-only copy of ``values``, nested mappings included."""
    return MappingProxyType({k: _frozen(v) if isinstance(v, Mapping) else v for k, v in values.items()})


def _thawed(values: Mapping[str, Any]) -> dict[str, Any]:
    """A plain copy of a :func:`_frozen` mapping, nested mappings included."""
    return {k: _thawed(v) if isinstance(v, Mapping) else v for k, v in values.items()}


# Whose each value is: see the module docstring's table.
_PAPER_HYPERPARAMS: Mapping[str, Any] = MappingProxyType(
    {
        "learning_rate": 1e-3,  # ours (Keras' Adam default; the paper gives none)
        "gamma": 0.1,  # paper: Table II
        "buffer_size": 10_000,  # paper: Table II
        "batch_size": 2048,  # paper: Table II
        "learning_starts": 2048,  # paper: Algorithm 1 trains once the replay holds one batch
        "train_freq": 1,  # paper: Algorithm 1, a training step per env step
        "gradient_steps": 1,  # paper: Algorithm 1
        "target_update_episodes": 5,  # authors' published code (Algorithm 1: every episode)
        "exploration_schedule": "exponential",  # epsilon x decay per finished episode: authors' code
        "exploration_initial_eps": 1.0,  # paper: Table II
        "exploration_final_eps": 0.001,  # paper: Table II
        "exploration_decay": 0.995,  # paper: Table II (per episode as in the authors' code, not per step)
    }
)
# Ours: the same algorithm with ~16x less compute per episode and 4x fewer episodes: smaller
# batches, a gradient step every 4 env steps, faster epsilon decay.
_FAST_HYPERPARAMS: Mapping[str, Any] = MappingProxyType(
    {
        **_PAPER_HYPERPARAMS,
        "batch_size": 256,
        "learning_starts": 1000,
        "train_freq": 4,
        "exploration_decay": 0.98,
    }
)

#: preset name -> :class:`Preset`: every preset, in the order the command line lists them. Read-only.
#: ``seconds_per_episode``: ours, measured on this project's 2-core machine (docs/training.md, "Presets").
PRESETS: Mapping[str, Preset] = MappingProxyType(
    {
        p.name: p
        for p in (
            # paper: Table I, 2000 MC trials
            Preset("paper", 2000, _PAPER_HYPERPARAMS, seconds_per_episode=0.75, zoo_file="double_dqn.yml"),
            Preset("fast", 500, _FAST_HYPERPARAMS, seconds_per_episode=0.18, zoo_file="double_dqn_fast.yml"),
            # Ours (docs/lookahead.md): the look-ahead agent, "fast" with the discount chosen on the validation
            # seeds (training seeds 100, 101; reset seeds 1_000_000..1_000_029; 100 m): gamma 0.5 / 0.8 / 0.9
            # kept 99.01 / 99.58 / 99.55% of the exact optimum (docs/results/lookahead/validation/).
            Preset(
                "lookahead",
                500,
                {**_FAST_HYPERPARAMS, "gamma": 0.8},
                seconds_per_episode=0.56,
                scenario={"lookahead_steps": 8, "candidate_rule": CandidateRule.LOOKAHEAD},
                zoo_file="double_dqn_lookahead.yml",
            ),
            Preset(
                "authors",
                1000,  # authors' code: MCtrials = 1000
                {
                    **_PAPER_HYPERPARAMS,
                    "learning_starts": 10_000,  # authors' code: MIN_REPLAY_MEMORY_SIZE
                    "gradient_steps": 20,  # authors' code: fit(..., epochs = 20) per env step (see the docstring)
                    "loss": "mse",  # authors' code: compile(loss = 'mse')
                },
                seconds_per_episode=12.9,
                policy_kwargs={"architecture": "authors", "features_extractor_kwargs": {"scaling": "authors"}},
            ),
        )
    }
)
#: The scenario fields of the authors' published code that ``ReqibaConfig`` has (``--env`` assignments):
#: 99 decisions per episode (``for(j in 1:(steps-1))`` with ``steps = 100``), flight along the x axis.
AUTHORS_SCENARIO: Mapping[str, Any] = MappingProxyType({"episode_steps": 99, "fixed_heading": True})


def get_preset(name: str) -> Preset:
    """The preset named ``name``: the one check of a preset name.

    :raises ReqibaValueError: ``preset=<name> is unknown: allowed [...]``.
    """
    found = PRESETS.get(name)
    if found is None:
        raise ReqibaValueError(f"preset={name!r} is unknown: allowed {sorted(PRESETS)}")
    return found


def estimated_seconds(name: str, episodes: int, episode_steps: int = 100) -> float:
    """Estimated training time (s) of preset ``name``: :meth:`Preset.estimated_seconds`.

    :param name: preset name.
    :param episodes: training episodes.
    :param episode_steps: decisions per episode (the scenario's ``episode_steps``).
    """
    return get_preset(name).estimated_seconds(episodes, episode_steps)


def format_duration(seconds: float) -> str:
    """``42 s``, ``1.5 min``, ``3.3 h``: a duration rounded for an estimate.

    :param seconds: the duration (s).
    """
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def preset(name: str) -> tuple[int, dict[str, Any]]:
    """(episodes, DoubleDQN kwargs) of a preset (a copy)."""
    found = get_preset(name)
    return found.episodes, found.hyperparams_with()


def preset_policy_kwargs(name: str, given: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The preset's policy kwargs with ``given`` on top (:meth:`Preset.policy_kwargs_with`); a copy."""
    return get_preset(name).policy_kwargs_with(given)


def preset_scenario(name: str) -> dict[str, Any]:
    """The ``ReqibaConfig`` fields a preset sets (a copy; empty for most presets)."""
    return get_preset(name).scenario_fields()
