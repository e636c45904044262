"""Tests of corrugation.pipeline.vision.presence."""

import json

import numpy as np
import pytest

from corrugation.pipeline.vision import presence


def test_shipped_model_loads_with_both_modes_and_signed_weights():
    """The shipped file is a valid model whose weights obey the features' signs."""
    model = presence.default_model()
    assert model.features == presence.MODEL_FEATURES
    signs = np.array([spec[3] for spec in presence.MODEL_FEATURES.values()])
    for mode in presence.MODES:
        coef = model.modes[mode]["coef"]
        assert np.all(coef * signs >= 0)
        assert 0 < model.threshold(mode) < 1
    assert model.metadata["recipe"]["split"] == "train"


def test_shipped_model_is_the_second_version_trained_on_every_family():
    """The shipped default is 2.0.0, fitted on frames of every scene family."""
    from corrugation.pipeline.vision import training
    model = presence.default_model()
    assert model.version == "2.0.0"
    families = model.metadata["recipe"]["ranges"]["families"]
    assert set(families) == set(training.FAMILIES)
    assert all(family["frames"] > 0 for family in families.values())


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


def test_a_model_of_fewer_features_still_loads_and_scores_on_them(tmp_path, fitted_model,
                                                                   fake_features):
    """A model file written before features were added (a first-version site model)
    loads and scores with its own features only."""
    data = fitted_model.to_json()
    keep = [i for i, name in enumerate(data["features"])
            if name not in ("crest_coherence", "train_extent")]
    names = [name for i, name in enumerate(data["features"]) if i in keep]
    data["features"] = {name: data["features"][name] for name in names}
    for params in data["modes"].values():
        for key in ("mean", "scale", "coef"):
            params[key] = [params[key][i] for i in keep]
    path = tmp_path / "old.json"
    path.write_text(json.dumps(data))
    old = presence.load_model(path)
    assert list(old.features) == names
    features = fake_features(True, np.random.default_rng(4))
    expected = presence.probability(old.modes["calibrated"],
                                    presence.feature_vector(features, old.features))
    assert old.score(features, "calibrated") == expected
    assert presence.feature_vector(features, old.features).size == len(names)
