"""Hyperparameter presets of :class:`reqiba_sb3.DoubleDQN` for ``Reqiba-v0``, and whose each choice is.

``paper`` follows the paper where it says something (Table II, Table I and Algorithm 1), the
authors' published code where the paper's Algorithm 1 and that code differ, and is ours where
both are silent; the zoo file ``zoo_configs/double_dqn.yml`` holds the same values (a test checks
it). ``fast`` is ours. ``authors`` follows the authors' published code (``REQIBAEvaluation.R`` of
their public repository, docs/reproduction/authors_code.md) wherever it can be set here, including
their Q-network and state scaling (:data:`PRESET_POLICY_KWARGS`). ``lookahead`` (ours,
docs/lookahead.md) trains the look-ahead agent: beyond the paper, its settings were chosen on
declared validation seeds. Episode counts assume one env.

A preset may carry scenario fields (:data:`PRESET_SCENARIOS`): ``reqiba train --preset NAME`` starts
from them, and the settings file's ``env``, ``--env`` and the field flags override them.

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

from typing import Any

from reqiba_sb3.common.errors import ReqibaValueError

#: preset name -> (episodes, DoubleDQN keyword arguments)
PRESETS: dict[str, tuple[int, dict[str, Any]]] = {
    # Whose each value is: see the module docstring's table.
    "paper": (
        2000,  # paper: Table I, 2000 MC trials of one episode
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
        },
    ),
    # Ours: the same algorithm with ~16x less compute per episode and 4x fewer episodes: smaller
    # batches, a gradient step every 4 env steps, faster epsilon decay.
    "fast": (
        500,
        {
            "learning_rate": 1e-3,
            "gamma": 0.1,
            "buffer_size": 10_000,
            "batch_size": 256,
            "learning_starts": 1000,
            "train_freq": 4,
            "gradient_steps": 1,
            "target_update_episodes": 5,
            "exploration_schedule": "exponential",
            "exploration_initial_eps": 1.0,
            "exploration_final_eps": 0.001,
            "exploration_decay": 0.98,
        },
    ),
}
#: preset name -> the ReqibaConfig fields it sets (a preset may carry scenario fields; flags override them).
PRESET_SCENARIOS: dict[str, dict[str, Any]] = {
    "lookahead": {"lookahead_steps": 8, "candidate_rule": "lookahead"},
}


# Ours (docs/lookahead.md): the look-ahead agent, "fast" with the discount chosen on the validation
# seeds (training seeds 100, 101; reset seeds 1_000_000..1_000_029; 100 m): gamma 0.5 / 0.8 / 0.9 kept
# 99.01 / 99.58 / 99.55% of the exact optimum (docs/results/lookahead/validation/).
PRESETS["lookahead"] = (500, {**PRESETS["fast"][1], "gamma": 0.8})

PRESETS["authors"] = (
    1000,  # authors' code: MCtrials = 1000
    {
        **PRESETS["paper"][1],
        "learning_starts": 10_000,  # authors' code: MIN_REPLAY_MEMORY_SIZE
        "gradient_steps": 20,  # authors' code: fit(..., epochs = 20) per env step (see the docstring)
        "loss": "mse",  # authors' code: compile(loss = 'mse')
    },
)

#: preset name -> ReqibaPolicy keyword arguments it sets (merged under the caller's ``policy_kwargs``).
PRESET_POLICY_KWARGS: dict[str, dict[str, Any]] = {
    "authors": {"architecture": "authors", "features_extractor_kwargs": {"scaling": "authors"}},
}
#: The scenario fields of the authors' published code that ``ReqibaConfig`` has (``--env`` assignments):
#: 99 decisions per episode (``for(j in 1:(steps-1))`` with ``steps = 100``), flight along the x axis.
AUTHORS_SCENARIO: dict[str, Any] = {"episode_steps": 99, "fixed_heading": True}


#: preset name -> seconds per training episode of 100 decisions, REQIBA on the default scenario, one torch
#: thread, on this project's 2-core machine (ours; the measurements are in docs/training.md, "Presets").
#: Used only for the estimate ``reqiba train`` prints before it starts.
PRESET_SECONDS_PER_EPISODE: dict[str, float] = {"fast": 0.18, "paper": 0.75, "lookahead": 0.56, "authors": 12.9}


def estimated_seconds(name: str, episodes: int, episode_steps: int = 100) -> float:
    """Estimated training time (s) of ``episodes`` episodes of ``episode_steps`` decisions with preset ``name``:
    :data:`PRESET_SECONDS_PER_EPISODE` scaled by the episode length (a machine as fast as ours; a busy one
    takes longer).

    :param name: preset name.
    :param episodes: training episodes.
    :param episode_steps: decisions per episode (the scenario's ``episode_steps``).
    """
    preset(name)  # validates the name
    return PRESET_SECONDS_PER_EPISODE[name] * episodes * episode_steps / 100


def format_duration(seconds: float) -> str:
    """``42 s``, ``1.5 min``, ``3.3 h``: a duration rounded for an estimate.

    :param seconds: the duration (s).
    """
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def preset_policy_kwargs(name: str, given: dict[str, Any] | None = None) -> dict[str, Any]:
    """The preset's :data:`PRESET_POLICY_KWARGS` with ``given`` on top (``features_extractor_kwargs`` merged
    key by key); a copy."""
    preset(name)  # validates the name
    ours = PRESET_POLICY_KWARGS.get(name, {})
    out = {**ours, **(given or {})}
    extractor = {**ours.get("features_extractor_kwargs", {}), **((given or {}).get("features_extractor_kwargs") or {})}
    if extractor:
        out["features_extractor_kwargs"] = extractor
    return out


def preset(name: str) -> tuple[int, dict[str, Any]]:
    """(episodes, DoubleDQN kwargs) of a preset (a copy)."""
    if name not in PRESETS:
        raise ReqibaValueError(f"preset={name!r} is unknown: allowed {sorted(PRESETS)}")
    episodes, kwargs = PRESETS[name]
    return episodes, dict(kwargs)


def preset_scenario(name: str) -> dict[str, Any]:
    """The ``ReqibaConfig`` fields a preset sets (a copy; empty for most presets)."""
    preset(name)  # validates the name
    return dict(PRESET_SCENARIOS.get(name, {}))
