"""Crafted policy tensors: set only into the built policy's state dict, exact names, dtypes and shapes, finite."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from model_file_crafting import rewrite, trained_model

from reqiba_sb3 import DoubleDQN
from reqiba_sb3.common.errors import ReqibaFileError
from reqiba_sb3.model_files import TENSORS_ENTRY, load_model, save_model

FIRST = "q_net.shared.0.weight"


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> tuple[DoubleDQN, Path]:
    model = trained_model(episodes=2)
    return model, save_model(model, tmp_path_factory.mktemp("tensors") / "m.zip")


def refused(path: Path, match: str) -> str:
    with pytest.raises(ReqibaFileError, match=match) as err:
        load_model(path)
    text = str(err.value)
    assert str(path) in text and "\n" not in text and len(text) < 800, text
    return text


def test_non_finite_weights_are_refused(saved, tmp_path: Path) -> None:
    _, path = saved
    crafted = rewrite(path, tmp_path / "nan.zip", tensors=lambda t: t[FIRST].fill_(float("nan")))
    refused(crafted, rf"has non-finite values in \['{FIRST}'\]")
    crafted = rewrite(path, tmp_path / "inf.zip", tensors=lambda t: t["q_net_target.shared.0.bias"].fill_(float("inf")))
    refused(crafted, r"non-finite values in \['q_net_target.shared.0.bias'\]")


def test_weights_that_overflow_the_q_values_are_refused(saved, tmp_path: Path) -> None:
    """1e38 is a finite float32, but the Q-values it gives are not: a NaN model would act as closest-BS."""
    _, path = saved
    crafted = rewrite(path, tmp_path / "huge.zip", tensors=lambda t: t[FIRST].fill_(1e38))
    refused(crafted, r"its Q-values on an observation of its space are not finite")


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (
            lambda t: t.update({FIRST: torch.zeros(128, 5)}),
            rf"{FIRST} is \('F32', \(128, 5\)\), expected \('F32', \(128, 32\)\)",
        ),
        (lambda t: t.update({FIRST: t[FIRST].double()}), rf"{FIRST} is \('F64', \(128, 32\)\)"),
        (lambda t: t.pop(FIRST), rf"missing \['{FIRST}'\]"),
        (lambda t: t.update({"__class__.__init__": torch.zeros(1)}), r"unexpected \['__class__.__init__'\]"),
        (lambda t: t.update({"q_net.evil.weight": torch.zeros(2)}), r"unexpected \['q_net.evil.weight'\]"),
    ],
)
def test_tensors_that_are_not_the_models_are_refused(saved, tmp_path: Path, edit, match: str) -> None:
    _, path = saved
    refused(
        rewrite(path, tmp_path / "bad.zip", tensors=edit), f"does not match the model its settings build.*: .*{match}"
    )


def test_a_damaged_tensors_entry_is_one_line(saved, tmp_path: Path) -> None:
    _, path = saved
    refused(rewrite(path, tmp_path / "junk.zip", entries={TENSORS_ENTRY: b"\x08" + bytes(7) + b"{}"}), r"truncated or")
    refused(rewrite(path, tmp_path / "none.zip", entries={TENSORS_ENTRY: None}), rf"has no entry '{TENSORS_ENTRY}'")
    header = b'{"x": {"dtype": "F32", "shape": [1000000000], "data_offsets": [0, 4000000000]}}'
    lying = len(header).to_bytes(8, "little") + header + bytes(16)
    refused(rewrite(path, tmp_path / "lying.zip", entries={TENSORS_ENTRY: lying}), r"truncated or not a safetensors")


def test_the_ipnn_tensors_must_be_the_recorded_ones(saved, tmp_path: Path) -> None:
    _, path = saved
    name = "q_net.features_extractor.ipnn.net.0.weight"
    crafted = rewrite(path, tmp_path / "ipnn.zip", tensors=lambda t: t[name].mul_(2.0))
    refused(crafted, r"the IPNN was rebuilt from saved_ipnn .* holds other tensors")
