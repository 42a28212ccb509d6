"""The prior static classifier (Galkin et al. 2020): features, dataset, training, weights files."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from safetensors.torch import save_file

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.baselines import Episode, PriorSupervised, make_env
from reqiba_sb3.baselines.prior.dataset import PriorDataset, generate_prior_dataset
from reqiba_sb3.baselines.prior.features import n_features, prior_features, proximity
from reqiba_sb3.baselines.prior.model import PriorClassifier, default_prior_weights_path
from reqiba_sb3.baselines.prior.train import slot_quality, train_prior
from reqiba_sb3.cli.main import main
from reqiba_sb3.common.errors import ReqibaFileError

CFG = ReqibaConfig()


@pytest.fixture(scope="module")
def small_dataset() -> PriorDataset:
    return generate_prior_dataset(CFG, 300, 10, seed=5)


def test_features_by_hand() -> None:
    obs = {
        "height_m": np.array([150.0]),
        "signal_power_dbm": np.array([-70.0, -80.0]),
        "candidate_distance_m": np.array([100.0, 300.0]),
        "interferer_distance_m": np.array([[50.0, 900.0, 0.0], [100.0, 0.0, 0.0]]),
        "interferer_mask": np.array([[1.0, 1.0, 0.0], [1.0, 0.0, 0.0]]),
    }
    x = prior_features(obs, n_nearest=2)
    assert x.shape == (n_features(2, 2),) == (9,)
    expected = [-70, -80, 0.5, 0.25, 100 / 150, 0.1, 0.5, 0.0, 1.5]  # proximity = 100 / (100 + d)
    assert x.tolist() == pytest.approx(expected, rel=1e-6)
    assert proximity(np.array([0.0]))[0] == 1.0
    batch = {k: np.stack([v, v]) for k, v in obs.items()}
    assert np.array_equal(prior_features(batch, 2), np.stack([x, x]))
    with pytest.raises(ValueError, match="n_nearest=4 is invalid: allowed an integer in 1..3"):
        prior_features(obs, n_nearest=4)


def test_dataset_is_seeded_and_labelled_by_the_best_slot(small_dataset: PriorDataset, tmp_path) -> None:
    again = generate_prior_dataset(CFG, 300, 10, seed=5)
    assert np.array_equal(small_dataset.features, again.features)
    assert np.array_equal(small_dataset.labels, again.labels)
    other = generate_prior_dataset(CFG, 5, 10, seed=6)
    assert not np.array_equal(other.features, small_dataset.features[:50])
    assert len(small_dataset) == 3000 and small_dataset.features.shape == (3000, n_features(10, 5))
    assert np.array_equal(small_dataset.labels, np.argmax(small_dataset.candidate_sinr, axis=1))
    assert np.all((small_dataset.height_m >= 20.0) & (small_dataset.height_m <= 200.0))
    assert np.unique(small_dataset.trial).size == 300
    # the height feature is the sample's height / 100 m
    assert np.allclose(small_dataset.features[:, -1], small_dataset.height_m / 100.0, rtol=1e-6)
    path = small_dataset.save(tmp_path / "ds.npz")
    loaded = PriorDataset.load(path)
    assert np.array_equal(loaded.features, small_dataset.features)
    (tmp_path / "bad.npz").write_bytes(b"not an npz")
    with pytest.raises(ValueError, match="not a readable"):
        PriorDataset.load(tmp_path / "bad.npz")
    with pytest.raises(ValueError, match="positions_per_scenario=101 is invalid"):
        generate_prior_dataset(CFG, 2, 101)
    with pytest.raises(ValueError, match="height_min_m=0.0"):
        generate_prior_dataset(CFG, 2, 5, height_min_m=0.0)


@pytest.mark.integration
def test_training_beats_the_fixed_slot_rules(small_dataset: PriorDataset) -> None:
    model, report = train_prior(small_dataset, 10, 5, epochs=6, seed=1)
    assert report.n_test == 300 and report.n_train == 2700
    assert report.test_accuracy > max(report.closest_accuracy, report.strongest_accuracy) + 0.08
    assert report.test_rate_ratio > max(report.closest_rate_ratio, report.strongest_rate_ratio) + 0.08
    again, report2 = train_prior(small_dataset, 10, 5, epochs=6, seed=1)
    for (k, v), (_, w) in zip(model.state_dict().items(), again.state_dict().items(), strict=True):
        assert torch.equal(v, w), k
    assert report2.test_accuracy == report.test_accuracy
    with pytest.raises(ValueError, match="columns, expected"):
        train_prior(small_dataset, 10, 4, epochs=1)
    with pytest.raises(ValueError, match="test_fraction=1.0"):
        train_prior(small_dataset, 10, 5, test_fraction=1.0)


def test_slot_quality_by_hand() -> None:
    sinr = np.array([[1.0, 3.0], [7.0, 7.0]])  # rates [1, 2], [3, 3]
    acc, ratio = slot_quality(sinr, np.array([0, 1]))
    assert acc == 0.5 and ratio == pytest.approx((0.5 + 1.0) / 2)


def test_save_load_round_trip_and_bad_files(tmp_path) -> None:
    model = PriorClassifier(4, 2, hidden=8)
    model.set_normalisation(np.random.default_rng(0).normal(size=(50, model.n_inputs)))
    path = model.save(tmp_path / "w.safetensors", {"note": "test"})
    assert not list(tmp_path.glob(".*tmp"))  # no temporary file left
    loaded = PriorClassifier.load(path)
    assert loaded.metadata["note"] == "test" and loaded.metadata["n_nearest"] == 2
    x = torch.randn(5, model.n_inputs)
    with torch.no_grad():
        assert torch.equal(model.eval()(x), loaded(x))

    with pytest.raises(ReqibaFileError, match="weights not found"):
        PriorClassifier.load(tmp_path / "missing.safetensors")
    (tmp_path / "junk.safetensors").write_bytes(b"\x00" * 3)
    with pytest.raises(ValueError, match="not a valid safetensors file"):
        PriorClassifier.load(tmp_path / "junk.safetensors")
    tensors = {k: v.clone() for k, v in model.state_dict().items()}
    save_file(tensors, str(tmp_path / "nometa.safetensors"))
    with pytest.raises(ValueError, match="no 'reqiba' JSON metadata"):
        PriorClassifier.load(tmp_path / "nometa.safetensors")
    meta = {"format": "something-else", "version": 1}
    save_file(tensors, str(tmp_path / "other.safetensors"), metadata={"reqiba": json.dumps(meta)})
    with pytest.raises(ValueError, match="format='something-else'"):
        PriorClassifier.load(tmp_path / "other.safetensors")
    good_meta = {"reqiba": json.dumps(loaded.metadata)}
    save_file(
        {k: v for k, v in tensors.items() if k != "feature_std"}, str(tmp_path / "miss.safetensors"), metadata=good_meta
    )
    with pytest.raises(ValueError, match=r"missing tensors \['feature_std'\]"):
        PriorClassifier.load(tmp_path / "miss.safetensors")
    bad = dict(tensors, **{"net.0.weight": torch.zeros(3, 3)})
    save_file(bad, str(tmp_path / "shape.safetensors"), metadata=good_meta)
    with pytest.raises(ValueError, match="'net.0.weight' has shape"):
        PriorClassifier.load(tmp_path / "shape.safetensors")


def test_shipped_weights_generalise_to_fresh_scenarios() -> None:
    model = PriorClassifier.load()
    assert model.hidden == 500 and model.n_candidates == 10 and model.n_nearest == 5
    assert [tuple(p.shape) for p in model.net.parameters()] == [(500, 71), (500,), (500, 500), (500,), (10, 500), (10,)]
    meta = model.metadata
    assert ReqibaConfig.from_dict(meta["config"]) == CFG and meta["report"]["test_accuracy"] > 0.55
    assert default_prior_weights_path().stat().st_size < 2_000_000
    fresh = generate_prior_dataset(CFG, 60, 10, seed=987_654)  # seeds the shipped dataset never used
    with torch.no_grad():
        pred = model(torch.as_tensor(fresh.features)).argmax(dim=1).numpy()
    acc, ratio = slot_quality(fresh.candidate_sinr, pred)
    closest = slot_quality(fresh.candidate_sinr, np.zeros(len(fresh), dtype=int))
    strongest = slot_quality(fresh.candidate_sinr, np.full(len(fresh), 5))
    assert acc > max(closest[0], strongest[0]) + 0.1
    assert ratio > max(closest[1], strongest[1]) + 0.1


def test_prior_scheme_batched_equals_per_observation() -> None:
    cfg = ReqibaConfig(episode_steps=25)
    scheme = PriorSupervised()
    ep = Episode.from_seed(cfg, 2, make_env(cfg))
    batched = scheme.select_slots(ep)
    probs = scheme.classifier.predict_proba(ep.observations)
    assert np.allclose(probs.sum(axis=1), 1.0, atol=1e-5)
    obs, _ = ep.reset()
    for t in range(ep.n_steps):
        assert int(scheme.slots_from_observation(obs)) == batched[t]
        obs, *_ = ep.env.step(int(batched[t]))
    small = ReqibaConfig(n_candidates=4, episode_steps=5)
    with pytest.raises(ValueError, match="retrain it with `reqiba prior-train`"):
        scheme.select_slots(Episode.from_seed(small, 0, make_env(small)))
    with pytest.raises(ValueError, match="weights or classifier, not both"):
        PriorSupervised(weights="x", classifier=scheme.classifier)


def test_prior_train_command(tmp_path, capsys) -> None:
    out = tmp_path / "prior.safetensors"
    args = [
        "prior-train",
        "--scenarios",
        "40",
        "--positions",
        "5",
        "--epochs",
        "2",
        "--no-progress",
        "--uav-speed-mps",
        "5",
        "--out",
        str(out),
        "--save-dataset",
        str(tmp_path / "ds.npz"),
    ]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "held-out accuracy" in text and str(out) in text
    model = PriorClassifier.load(out)
    assert model.metadata["config"]["uav_speed_mps"] == 5.0
    assert model.metadata["dataset"]["samples"] == 200 and model.metadata["report"]["n_test"] == 20
    # retraining from the saved dataset reproduces the weights exactly
    out2 = tmp_path / "prior2.safetensors"
    assert (
        main(
            [
                "prior-train",
                "--dataset",
                str(tmp_path / "ds.npz"),
                "--epochs",
                "2",
                "--uav-speed-mps",
                "5",
                "--out",
                str(out2),
            ]
        )
        == 0
    )
    again = PriorClassifier.load(out2)
    for k, v in model.state_dict().items():
        assert torch.equal(v, again.state_dict()[k]), k
    ev = tmp_path / "ev"
    assert (
        main(
            [
                "evaluate",
                "--schemes",
                "prior_supervised",
                "closest",
                "--prior-weights",
                str(out),
                "--episodes",
                "2",
                "--no-optimum",
                "--no-progress",
                "--out-dir",
                str(ev),
                "--uav-speed-mps",
                "5",
            ]
        )
        == 0
    )
    assert "prior_supervised" in (ev / "summary.md").read_text()
