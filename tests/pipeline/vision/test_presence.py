"""Tests of corrugation.pipeline.vision.presence."""

import json

import numpy as np
import pytest

from corrugation.pipeline.vision import presence


def test_shipped_model_loads_with_both_modes_and_signed_weights():
    """The shipped file is a valid model whose weights obey the features' signs."""
    model = presence.default_model()
    signs = np.array([spec[3] for spec in presence.MODEL_FEATURES.values()])
    for mode in presence.MODES:
        coef = model.modes[mode]["coef"]
        assert np.all(coef * signs >= 0)
        assert 0 < model.threshold(mode) < 1
    assert model.metadata["recipe"]["split"] == "train"


def test_save_and_load_round_trip(tmp_path, fitted_model, fake_features):
    """A saved model scores exactly like the fitted one after loading."""
    model = fitted_model
    path = tmp_path / "model.json"
    presence.save_model(model, path)
    loaded = presence.load_model(path)
    features = fake_features(True, np.random.default_rng(2))
    assert loaded.score(features, "uncalibrated") == model.score(features, "uncalibrated")
    assert loaded.version == "test"


@pytest.mark.parametrize("content, message", [
    ("not json", "not a readable model file"),
    ('{"format": "other"}', "not a corrugation-ripple-presence model file"),
    ('{"format": "corrugation-ripple-presence", "features": {"x": []}}', "differ"),
], ids=["garbage", "other format", "other features"])
def test_bad_model_files_are_refused(tmp_path, content, message):
    """Files that are not this version's model give a ValueError naming the problem."""
    path = tmp_path / "model.json"
    path.write_text(content)
    with pytest.raises(ValueError, match=message):
        presence.load_model(path)


def test_a_model_missing_a_mode_is_refused(tmp_path, fitted_model):
    """Both analysis modes must be present."""
    data = fitted_model.to_json()
    del data["modes"]["uncalibrated"]
    path = tmp_path / "model.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="lacks the mode"):
        presence.load_model(path)


def test_infinite_ratios_are_clipped(fake_features):
    """An infinite orientation ratio (no energy across the road) gives a finite vector."""
    features = fake_features(True, np.random.default_rng(0))
    features["orientation_ratio"] = float("inf")
    vector = presence.feature_vector(features)
    assert np.all(np.isfinite(vector))
