"""Tests of corrugation.pipeline.vision.heldout."""

import math

import numpy as np
import pytest

from corrugation.pipeline.vision import classifier, heldout, presence


def fake_frame(rippled, rng, fake_features, qc_ok=True, windows=3):
    """A measured frame (as labelled_windows gives) with fake window features."""
    frame = {"ripple_present": rippled}
    for mode in presence.MODES:
        frame[mode] = {"qc_ok": qc_ok,
                       "windows": [fake_features(rippled, rng) for _ in range(windows)]
                       if qc_ok else []}
    return frame


def test_family_metrics_within_a_family_with_both_kinds():
    """Precision, recall and AUC of a mixed family; frames not analysed are left out."""
    truth = [True, True, False, False, True]
    scores = np.array([0.9, 0.4, 0.6, 0.1, np.nan])
    metrics = heldout.family_metrics(truth, scores, 0.5)
    assert metrics["frames"] == 5 and metrics["analysed"] == 4 and metrics["rippled"] == 2
    assert metrics["precision"] == 0.5 and metrics["recall"] == 0.5
    assert metrics["flagged"] == 0.5
    assert metrics["roc_auc"] == 0.75 and metrics["auc_basis"] == "family"


def test_a_negative_familys_auc_is_against_the_reference_ripples():
    """A family without ripples has no recall; its AUC ranks the reference's rippled
    frames against it, and its flagged share is its false alarms."""
    metrics = heldout.family_metrics([False] * 4, np.array([0.2, 0.7, 0.1, 0.3]), 0.5,
                                     reference_scores=np.array([0.8, 0.6, np.nan]))
    assert metrics["recall"] is None and metrics["precision"] == 0.0
    assert metrics["flagged"] == 0.25
    assert metrics["roc_auc"] == pytest.approx(7 / 8) and metrics["auc_basis"] == "reference"
    alone = heldout.family_metrics([False] * 2, np.array([0.2, 0.1]), 0.5)
    assert alone["roc_auc"] is None and alone["precision"] is None


def test_frame_scores_follow_the_detector(fitted_model, fake_features):
    """Calibrated frames take their best window, uncalibrated ones the mean; a frame
    that failed QC scores NaN."""
    rng = np.random.default_rng(0)
    frames = [fake_frame(True, rng, fake_features), fake_frame(False, rng, fake_features),
              fake_frame(True, rng, fake_features, qc_ok=False)]
    for mode, combine in (("calibrated", max), ("uncalibrated", np.mean)):
        scores = heldout.frame_scores(fitted_model, frames, mode)
        for frame, score in zip(frames[:2], scores):
            expected = combine([fitted_model.score(w, mode) for w in frame[mode]["windows"]])
            assert score == pytest.approx(expected)
        assert math.isnan(scores[2])


def test_leave_one_family_out_fits_without_the_family(fake_features):
    """Each family is scored by the model fitted on the other families' windows only."""
    rng = np.random.default_rng(1)
    samples, groups = {}, {}
    for mode in presence.MODES:
        labels = [bool(i % 2) for i in range(60)]
        samples[mode] = ([fake_features(label, rng) for label in labels], labels)
        groups[mode] = ["a"] * 20 + ["b"] * 20 + ["c"] * 20
    train = {"samples": samples, "groups": groups}
    evaluation = {name: [fake_frame(bool(i % 2), rng, fake_features) for i in range(8)]
                  for name in ("a", "b")}
    results = heldout.leave_one_family_out(train, evaluation, reference="a")
    for family in ("a", "b"):
        assert results[family]["windows_left_out"] == {m: 20 for m in presence.MODES}
        modes = {}
        for mode in presence.MODES:
            keep = [g != family for g in groups[mode]]
            features = [f for f, k in zip(samples[mode][0], keep) if k]
            labels = [y for y, k in zip(samples[mode][1], keep) if k]
            modes[mode] = classifier.fit_mode(features, labels)
        expected = heldout.model_family_metrics(
            presence.PresenceModel(modes=modes, version="x", metadata={}),
            {family: evaluation[family]})[family]
        for mode in presence.MODES:
            assert results[family][mode] == expected[mode]
            assert results[family][mode]["roc_auc"] > 0.9


@pytest.fixture(scope="module")
def rendered_families():
    """Rendered frames of three families: training windows (320 x 240) and evaluation
    frames (960 x 720, other seeds)."""
    from corrugation.pipeline.vision import training
    size = (320, 240)
    drawn = [(family, spec) for family, count in (("core", 10), ("gravel", 10), ("rumble", 4))
             for spec in training.scene_specs(family, count, 0, image_size_px=(960, 720))]
    # Training frames from the training split's streams, evaluation ones from others.
    everything = training.draw_scenes("train", 200, 0, image_size_px=size)
    train_drawn = [(f, s) for family, count in (("core", 8), ("gravel", 8), ("rumble", 4))
                   for f, s in [d for d in everything if d[0] == family][:count]]
    train = training.labelled_windows([s for _, s in train_drawn], workers=2,
                                      families=[f for f, _ in train_drawn])
    measured = training.labelled_windows([s for _, s in drawn], workers=2, paving=False,
                                         families=[f for f, _ in drawn])
    evaluation = {}
    for frame in measured["frames"]:
        evaluation.setdefault(frame["family"], []).append(frame)
    return train, evaluation


def test_held_out_families_are_scored_without_their_own_windows(rendered_families):
    """On rendered frames, each family's model leaves out exactly that family's
    training windows, and every family gets its metrics in both modes (the
    look-alike family its AUC against the core's ripples)."""
    train, evaluation = rendered_families
    results = heldout.leave_one_family_out(train, evaluation)
    for family in evaluation:
        for mode in presence.MODES:
            left = results[family]["windows_left_out"][mode]
            assert left == train["groups"][mode].count(family) > 0
            assert results[family][mode]["frames"] == len(evaluation[family])
    assert results["rumble"]["calibrated"]["auc_basis"] == "reference"
    assert results["core"]["uncalibrated"]["auc_basis"] == "family"


def test_the_shipped_model_ranks_rendered_ripples_first(rendered_families):
    """The shipped model ranks held-out rendered ripples on snow and gravel above
    their smooth frames, and the core's ripples above rumble strips (calibrated);
    uncalibrated, waves from 0.4 m (the view of a 960 px frame does not resolve the
    shortest ones, docs/DETECTOR.md)."""
    _, evaluation = rendered_families
    model = presence.default_model()
    results = heldout.model_family_metrics(model, evaluation)
    for family in ("core", "gravel"):
        assert results[family]["calibrated"]["roc_auc"] >= 0.9, family
        resolved = [frame for frame in evaluation[family]
                    if not frame["ripple_present"] or frame["ripple_wavelength_m"] >= 0.4]
        scores = heldout.frame_scores(model, resolved, "uncalibrated")
        metrics = heldout.family_metrics([f["ripple_present"] for f in resolved], scores,
                                         model.threshold("uncalibrated"))
        assert metrics["rippled"] >= 3 and metrics["roc_auc"] >= 0.9, family
    assert results["rumble"]["calibrated"]["roc_auc"] >= 0.9
