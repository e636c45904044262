"""Tests of corrugation.pipeline.vision.presence."""

import json

import numpy as np
import pytest

from corrugation.pipeline.vision import presence


def fake_features(rippled, rng):
    """Feature dicts drawn around ripple-like or smooth-like values."""
    if rippled:
        p2b, acf, orient = 10 ** rng.uniform(1.5, 3), rng.uniform(0.5, 0.95), 10 ** rng.uniform(0, 1)
        agreement = rng.uniform(0.6, 1.0)
    else:
        p2b, acf, orient = 10 ** rng.uniform(0, 1.0), rng.uniform(-0.1, 0.3), 10 ** rng.uniform(-1, 0.2)
        agreement = rng.uniform(0.0, 0.4)
    return {"peak_to_background": p2b, "autocorrelation": acf, "orientation_ratio": orient,
            "strip_agreement": agreement,
            "cross_periodicity": 10 ** rng.uniform(0.8, 1.5), "harmonicity": rng.uniform(0, 0.5),
            "band_energy": rng.uniform(0.3, 0.9)}


def fitted(seed=0, n=80):
    """A model fitted on separable fake features in both modes."""
    rng = np.random.default_rng(seed)
    labels = [bool(i % 2) for i in range(n)]
    feats = [fake_features(label, rng) for label in labels]
    return presence.fit({mode: (feats, labels) for mode in presence.MODES},
                        version="test", recipe={"fake": True})


def test_shipped_model_loads_with_both_modes_and_signed_weights():
    """The shipped file is a valid model whose weights obey the features' signs."""
    model = presence.default_model()
    signs = np.array([spec[3] for spec in presence.MODEL_FEATURES.values()])
    for mode in presence.MODES:
        coef = model.modes[mode]["coef"]
        assert np.all(coef * signs >= 0)
        assert 0 < model.threshold(mode) < 1
    assert model.metadata["recipe"]["split"] == "train"


def test_fit_separates_and_reports_cross_validated_metrics():
    """A fit on separable features scores rippled windows high and reports its CV AUC."""
    model = fitted()
    rng = np.random.default_rng(5)
    assert model.score(fake_features(True, rng), "calibrated") > 0.8
    assert model.score(fake_features(False, rng), "calibrated") < 0.2
    assert model.metadata["metrics"]["calibrated"]["cv_roc_auc"] > 0.95


def test_weights_keep_their_signs_even_when_the_data_pull_the_other_way():
    """A veto feature that happens to rise with ripples in the data gets weight 0, not positive."""
    rng = np.random.default_rng(1)
    labels = [bool(i % 2) for i in range(60)]
    feats = []
    for label in labels:
        f = fake_features(label, rng)
        f["harmonicity"] = 2.5 if label else 0.1  # spurious: harmonics "for" ripples
        feats.append(f)
    model = presence.fit({mode: (feats, labels) for mode in presence.MODES},
                         version="t", recipe={})
    index = list(presence.MODEL_FEATURES).index("harmonicity")
    assert model.modes["calibrated"]["coef"][index] <= 0


def test_save_and_load_round_trip(tmp_path):
    """A saved model scores exactly like the fitted one after loading."""
    model = fitted()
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


def test_a_model_missing_a_mode_is_refused(tmp_path):
    """Both analysis modes must be present."""
    data = fitted().to_json()
    del data["modes"]["uncalibrated"]
    path = tmp_path / "model.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="lacks the mode"):
        presence.load_model(path)


def test_infinite_ratios_are_clipped():
    """An infinite orientation ratio (no energy across the road) gives a finite vector."""
    features = fake_features(True, np.random.default_rng(0))
    features["orientation_ratio"] = float("inf")
    vector = presence.feature_vector(features)
    assert np.all(np.isfinite(vector))
