"""The REQIBA TensorBoard dashboard: tag names and the "Custom Scalars" layout.

TensorBoard's Custom Scalars tab shows charts described by a layout written once into a run.
Each chart of a layout lists tag *regular expressions* (matched with ``re.match`` against every
tag of the run); :func:`reqiba_layout` anchors every one with ``$`` so that a chart shows exactly
the tags it names. :func:`layout_tags` lists those tags so tests (and users) can check that they
exist in a run.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from typing import Any

from stable_baselines3 import A2C, DQN, PPO
from stable_baselines3.common.logger import Logger, TensorBoardOutputFormat

from reqiba_sb3.common.errors import ReqibaValueError

#: Episode-summary keys (of ``info["reqiba_episode"]``) logged by the callbacks, in logging order.
#: ``steps`` (constant for a configuration) is not logged.
METRIC_KEYS: tuple[str, ...] = (
    "throughput",
    "rate",
    "handovers",
    "handover_rate_per_min",
    "mean_sinr_db",
    "normalised_throughput",
    "closest_throughput",
    "closest_rate",
    "closest_handovers",
    "closest_handover_rate_per_min",
    "closest_mean_sinr_db",
)
#: Prefix of the per-episode training tags (``reqiba/throughput`` ...).
TRAIN_PREFIX = "reqiba/"
#: Prefix of the rolling-mean training tags (``reqiba/rolling/throughput`` ...).
ROLLING_PREFIX = "reqiba/rolling/"
#: Tag of the number of finished episodes counted so far.
EPISODES_TAG = "reqiba/episodes"
#: Prefix of the evaluation tags (``eval/throughput`` ...).
EVAL_PREFIX = "eval/"
#: Title of the dashboard's category in the Custom Scalars tab.
BOARD_TITLE = "REQIBA"
#: Sub-directory of a run's log directory holding the closest BS's series under the agent's tag names (a run
#: of its own in TensorBoard, drawn in its own colour beside the agent's).
REFERENCE_RUN = "closest_bs"
#: Summary keys the reference run repeats (``closest_<key>`` of the agent's run, under ``<key>``).
REFERENCE_KEYS: tuple[str, ...] = ("throughput", "rate", "handovers", "handover_rate_per_min", "mean_sinr_db")
#: Tag SB3's DQN family logs its epsilon under.
EXPLORATION_TAG = "rollout/exploration_rate"


def train_tag(key: str) -> str:
    """Per-episode training tag of a summary key, e.g. ``reqiba/throughput``.

    :param key: one of :data:`METRIC_KEYS`.
    """
    return TRAIN_PREFIX + _checked(key)


def rolling_tag(key: str) -> str:
    """Rolling-mean training tag of a summary key, e.g. ``reqiba/rolling/throughput``.

    :param key: one of :data:`METRIC_KEYS`.
    """
    return ROLLING_PREFIX + _checked(key)


def eval_tag(key: str) -> str:
    """Evaluation tag of a summary key (mean over the evaluation seeds), e.g. ``eval/throughput``.

    :param key: one of :data:`METRIC_KEYS`.
    """
    return EVAL_PREFIX + _checked(key)


def _checked(key: str) -> str:
    if key not in METRIC_KEYS:
        raise ReqibaValueError(f"metric key={key!r} is unknown: allowed {list(METRIC_KEYS)}")
    return key


def reqiba_layout(
    rolling_window: int,
    exploration_tags: Sequence[str] = (EXPLORATION_TAG,),
    loss_tags: Sequence[str] = ("train/loss",),
    eval_charts: bool = False,
    reference_run: bool = False,
) -> dict[str, dict[str, list[Any]]]:
    """The Custom Scalars layout of the REQIBA board, in the form ``SummaryWriter.add_custom_scalars`` takes.

    Charts: episode throughput (agent vs closest BS, per episode and rolling mean), handover rate
    per minute (agent vs closest BS), normalised throughput (per episode and rolling mean), mean
    SINR of the chosen links, and, when tags are given, exploration rate and loss. A chart whose
    tag list is empty is left out, so the layout names only tags the run will contain. With
    ``eval_charts`` it adds the ``eval/`` charts of :class:`~reqiba_sb3.callbacks.ReqibaEvalCallback`
    (throughput agent vs closest BS, normalised throughput, handover rate agent vs closest BS).

    :param rolling_window: N of the rolling means (episodes), used in chart titles only.
    :param exploration_tags: tags of the exploration rate (``()`` for algorithms without one).
    :param loss_tags: tags of the training loss(es) (``()`` to leave the chart out).
    :param eval_charts: add the evaluation charts (only when the run has a ``ReqibaEvalCallback``).
    :param reference_run: the closest BS's training series are a run of their own (a sub-directory,
        :data:`REFERENCE_RUN`, with the agent's tag names): an "agent vs closest BS" chart then names the agent's
        tag only, and TensorBoard draws each run in its own colour.
    :return: ``{"REQIBA": {chart title: ["Multiline", [anchored tag regexes]]}}``.
    """
    n = rolling_window

    def versus(tag: Any, key: str) -> list[str]:
        return [tag(key)] if reference_run else [tag(key), tag(f"closest_{key}")]

    charts: dict[str, list[str]] = {
        "throughput per episode (bit/s/Hz): agent vs closest BS": versus(train_tag, "throughput"),
        f"throughput, mean of last {n} episodes: agent vs closest BS": versus(rolling_tag, "throughput"),
        "handover rate (per minute): agent vs closest BS": versus(train_tag, "handover_rate_per_min"),
        f"handover rate, mean of last {n} episodes: agent vs closest BS": versus(rolling_tag, "handover_rate_per_min"),
        f"normalised throughput (agent / closest BS): episode and mean of last {n}": [
            train_tag("normalised_throughput"),
            rolling_tag("normalised_throughput"),
        ],
        "mean SINR of the chosen links (dB): agent vs closest BS": versus(train_tag, "mean_sinr_db"),
        "exploration rate": list(exploration_tags),
        "loss": list(loss_tags),
    }
    if eval_charts:
        charts["evaluation: mean throughput over the seeds, agent vs closest BS"] = versus(eval_tag, "throughput")
        charts["evaluation: mean normalised throughput"] = [eval_tag("normalised_throughput")]
        charts["evaluation: handover rate (per minute), agent vs closest BS"] = versus(
            eval_tag, "handover_rate_per_min"
        )
    return {BOARD_TITLE: {title: ["Multiline", [_anchored(t) for t in tags]] for title, tags in charts.items() if tags}}


def layout_tags(layout: dict[str, dict[str, list[Any]]]) -> list[str]:
    """The tags named by a layout built by :func:`reqiba_layout` (its regexes with the anchor removed).

    :param layout: a layout as returned by :func:`reqiba_layout`.
    """
    tags: list[str] = []
    for charts in layout.values():
        for _kind, regexes in charts.values():
            tags.extend(_unanchored(r) for r in regexes)
    return tags


def missing_tags(layout: dict[str, dict[str, list[Any]]], existing: Iterable[str]) -> list[str]:
    """Regexes of a layout that match none of the ``existing`` tags (as TensorBoard matches them).

    :param layout: a Custom Scalars layout (``{category: {title: [kind, regexes]}}``).
    :param existing: the tags present in a run.
    """
    existing = list(existing)
    return [
        regex
        for charts in layout.values()
        for _kind, regexes in charts.values()
        for regex in regexes
        if not any(re.match(regex, tag) for tag in existing)
    ]


def tensorboard_writer(logger: Logger) -> Any | None:
    """The ``SummaryWriter`` of the logger's TensorBoard output, or ``None`` when it has none.

    :param logger: an SB3 logger (``model.logger``).
    """
    for fmt in logger.output_formats:
        if isinstance(fmt, TensorBoardOutputFormat):
            return fmt.writer
    return None


def algorithm_tags(model: Any) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The exploration-rate and loss tags an SB3 algorithm logs (for :func:`reqiba_layout`).

    DQN and its subclasses log ``rollout/exploration_rate`` and ``train/loss``; PPO logs
    ``train/loss``; A2C ``train/policy_loss`` and ``train/value_loss``; other algorithms get no
    exploration or loss chart.

    :param model: the SB3 algorithm instance.
    :return: ``(exploration_tags, loss_tags)``.
    """
    exploration = (EXPLORATION_TAG,) if isinstance(model, DQN) else ()
    if isinstance(model, DQN | PPO):
        loss: tuple[str, ...] = ("train/loss",)
    elif isinstance(model, A2C):
        loss = ("train/policy_loss", "train/value_loss")
    else:
        loss = ()
    return exploration, loss


def _anchored(tag: str) -> str:
    return re.escape(tag) + "$"


def _unanchored(regex: str) -> str:
    return re.sub(r"\\(.)", r"\1", regex.removesuffix("$"))
