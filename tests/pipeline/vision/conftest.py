"""Fixtures of the vision tests: fake feature dicts and a presence model fitted on them."""

import numpy as np
import pytest

from corrugation.pipeline.vision import classifier, presence


def _fake_features(rippled, rng):
    """A feature dict drawn around ripple-like or smooth-like values."""
    if rippled:
        p2b, acf, orient = 10 ** rng.uniform(1.5, 3), rng.uniform(0.5, 0.95), 10 ** rng.uniform(0, 1)
        agreement, coherence, extent = rng.uniform(0.6, 1.0), rng.uniform(0.85, 1.0), rng.uniform(0.7, 1.0)
    else:
        p2b, acf, orient = 10 ** rng.uniform(0, 1.0), rng.uniform(-0.1, 0.3), 10 ** rng.uniform(-1, 0.2)
        agreement, coherence, extent = rng.uniform(0.0, 0.4), rng.uniform(0.3, 0.8), rng.uniform(0.2, 0.7)
    return {"peak_to_background": p2b, "autocorrelation": acf, "orientation_ratio": orient,
            "strip_agreement": agreement, "crest_coherence": coherence, "train_extent": extent,
            "cross_periodicity": 10 ** rng.uniform(0.8, 1.5), "harmonicity": rng.uniform(0, 0.5),
            "band_energy": rng.uniform(0.3, 0.9)}


@pytest.fixture
def fake_features():
    """fake_features(rippled, rng) -> a ripple-like or smooth-like feature dict."""
    return _fake_features


@pytest.fixture(scope="session")
def fitted_model():
    """A presence model fitted on 80 separable fake windows in both modes."""
    rng = np.random.default_rng(0)
    labels = [bool(i % 2) for i in range(80)]
    feats = [_fake_features(label, rng) for label in labels]
    return classifier.fit_presence_model({mode: (feats, labels) for mode in presence.MODES},
                                         version="test", recipe={"fake": True})
