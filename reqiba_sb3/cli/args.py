"""Command-line helpers shared by the ``reqiba`` subcommands.

``KEY=VALUE`` lists (:func:`parse_assignments`), and the scenario configuration: a YAML/JSON file,
``--env FIELD=VALUE`` and one flag per field. Values are read by :mod:`reqiba_sb3.common.yaml_loader`
(YAML 1.2 floats: ``noise_w=8e-13`` is a number).

``--config FILE`` reads a mapping of ``ReqibaConfig`` field names to values, or a ``reqiba train``
settings file, whose ``env`` mapping is used (its training keys do not apply to evaluation).
``--env FIELD=VALUE ...`` (as in ``reqiba train``) overrides the file, and each field's own flag
(``uav_height_m`` -> ``--uav-height-m``) overrides both. Values are validated by
:class:`~reqiba_sb3.config.ReqibaConfig` (errors name the field).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
from pathlib import Path
from typing import Any, Protocol

from reqiba_sb3.common.errors import ReqibaFileError, ReqibaValueError
from reqiba_sb3.common.yaml_loader import read_mapping_file, scalar
from reqiba_sb3.config import FIELD_CHOICES, ReqibaConfig
from reqiba_sb3.ipnn.inference import check_scenario_weights

_DEST_PREFIX = "cfg_"


class ArgumentAdder(Protocol):
    """An ``argparse`` parser or argument group."""

    def add_argument(self, *args: Any, **kwargs: Any) -> Any: ...


def parse_assignments(items: list[str] | None, flag: str) -> dict[str, Any]:
    """``["a=1", "b=x", "c=8e-13"]`` -> ``{"a": 1, "b": "x", "c": 8e-13}`` (values read by
    :func:`reqiba_sb3.common.yaml_loader.scalar`: YAML scalars with YAML 1.2 floats).

    :param items: the ``KEY=VALUE`` strings given to ``flag``.
    :param flag: the option's name, for the error message.
    """
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ReqibaValueError(f"{flag} entry {item!r} is invalid: expected KEY=VALUE, e.g. {flag} uav_height_m=50")
        out[key.strip()] = scalar(value)
    return out


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--config FILE``, ``--env FIELD=VALUE ...`` and one flag per ``ReqibaConfig`` field (all unset)."""
    group = parser.add_argument_group("scenario", "ReqibaConfig fields (override --config; defaults: paper Table I/II)")
    group.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE",
        help="YAML/JSON mapping of fields (or a `reqiba train` settings file: its `env` mapping)",
    )
    group.add_argument("--env", nargs="*", default=None, metavar="FIELD=VALUE", help="fields, e.g. uav_height_m=50")
    add_field_arguments(group)


def add_field_arguments(group: ArgumentAdder) -> None:
    """Add one flag per ``ReqibaConfig`` field (``uav_height_m`` -> ``--uav-height-m``), all unset by default."""
    defaults = ReqibaConfig()
    for f in dataclasses.fields(ReqibaConfig):
        default = getattr(defaults, f.name)
        flag = "--" + f.name.replace("_", "-")
        kwargs: dict[str, Any] = {"dest": _DEST_PREFIX + f.name, "default": None}
        if isinstance(default, bool):
            kwargs.update(type=_parse_bool, metavar="BOOL")
        elif isinstance(default, int):
            kwargs.update(type=int, metavar="INT")
        elif isinstance(default, float):
            kwargs.update(type=float, metavar="FLOAT")
        elif f.name in FIELD_CHOICES:
            kwargs.update(type=str, choices=FIELD_CHOICES[f.name])
        else:
            kwargs.update(type=str, metavar="PATH")
        group.add_argument(flag, help=f"(default {default})", **kwargs)


def field_values(args: argparse.Namespace) -> dict[str, Any]:
    """The ``ReqibaConfig`` fields given by their own flags (:func:`add_field_arguments`)."""
    values: dict[str, Any] = {}
    for f in dataclasses.fields(ReqibaConfig):
        v = getattr(args, _DEST_PREFIX + f.name, None)
        if v is not None:
            values[f.name] = v
    return values


def config_values(args: argparse.Namespace) -> dict[str, Any]:
    """The scenario fields the user gave: ``--config``, then ``--env``, then the field flags (later ones
    win); not validated yet, empty when none was given."""
    values: dict[str, Any] = {}
    if getattr(args, "config", None) is not None:
        values.update(load_config_file(args.config))
    values.update(parse_assignments(getattr(args, "env", None), "--env"))
    values.update(field_values(args))
    return values


def config_from_args(args: argparse.Namespace) -> ReqibaConfig:
    """The configuration of :func:`config_values` (defaults: the paper's Table I/II), with its IPNN
    weights file checked before anything runs
    (:func:`~reqiba_sb3.ipnn.inference.check_scenario_weights`)."""
    config = ReqibaConfig.from_dict(config_values(args))
    check_scenario_weights(config)
    return config


def load_config_file(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a YAML or JSON mapping of ReqibaConfig fields, or the ``env`` mapping of a settings file
    with an ``env`` key (not validated yet; errors name the file)."""
    data = read_mapping_file(path, "config file")
    if "env" in data:
        env = data["env"] or {}
        if not isinstance(env, dict):
            raise ReqibaFileError(
                f"config file {path}: 'env' must map ReqibaConfig fields to values, not {type(env).__name__}"
            )
        return env
    return data


def _parse_bool(text: str) -> bool:
    low = text.strip().lower()
    if low in ("1", "true", "yes", "on"):
        return True
    if low in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"{text!r} is not a boolean: use true/false")
