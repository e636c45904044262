"""Held-out scene families: each family scored by a model that never saw it.

The training recipe is a set of scene families (:data:`training.FAMILIES`) whose
generating factors do not overlap. :func:`leave_one_family_out` fits, for each
family, a presence model on the training windows of every *other* family and
scores that family's evaluation frames (drawn from other seeds and snow surfaces)
with it, frame by frame as the detector does (:func:`detect.frame_score`);
:func:`model_family_metrics` scores them with one given model (the shipped one).
:func:`family_metrics` gives a family's precision and recall at the model's
threshold and its ROC AUC: within the family when it has frames of both kinds;
for a family of look-alike negatives (no ripples) against the rippled frames of
the reference family (the core: can the detector rank true ripples above the
look-alikes?), and its ``flagged`` share (false alarms) alone.

This module imports scikit-learn (through :mod:`classifier`); the detector does not.
"""

import numpy as np
from sklearn.metrics import roc_auc_score

from corrugation.pipeline.vision import classifier, detect, presence

#: The family whose rippled frames a negative family's AUC is measured against.
REFERENCE_FAMILY = "core"


def frame_scores(model, frames, mode):
    """Scores of frames (:func:`training.labelled_windows`' ``frames``) in one mode.

    Parameters
    ----------
    model : presence.PresenceModel
        The presence model.
    frames : sequence of dict
        Measured frames, each with ``mode`` -> ``qc_ok`` and ``windows``.
    mode : {"calibrated", "uncalibrated"}
        The analysis mode.

    Returns
    -------
    numpy.ndarray
        One score [0-1] per frame, NaN for a frame that failed QC or had no window.
    """
    scores = np.full(len(frames), np.nan)
    for i, frame in enumerate(frames):
        windows = frame[mode]["windows"]
        if frame[mode]["qc_ok"] and windows:
            scores[i] = detect.frame_score(model, windows, mode)[0]
    return scores


def family_metrics(truth, scores, threshold, reference_scores=None):
    """Metrics of one family's frames.

    Parameters
    ----------
    truth : sequence of bool
        Ripples or not, per frame.
    scores : numpy.ndarray
        Score per frame, NaN for frames not analysed.
    threshold : float
        The model's presence threshold [-].
    reference_scores : numpy.ndarray, optional
        Scores of the reference family's rippled frames, for the AUC of a family
        without ripples.

    Returns
    -------
    dict
        ``frames``, ``analysed`` (frames that passed QC), ``rippled`` (of those),
        ``precision`` and ``recall`` (None when undefined), ``flagged`` (share of
        the analysed smooth frames scored as ripples; None without any), ``roc_auc``
        (None when undefined) and ``auc_basis`` (``"family"``, ``"reference"`` or
        None).
    """
    truth = np.asarray(truth, bool)
    scores = np.asarray(scores, float)
    ok = np.isfinite(scores)
    truth, scores = truth[ok], scores[ok]
    said = scores >= threshold
    metrics = {"frames": int(ok.size), "analysed": int(ok.sum()),
               "rippled": int(truth.sum()), "precision": None, "recall": None,
               "flagged": None, "roc_auc": None, "auc_basis": None}
    if said.any():
        metrics["precision"] = float(np.mean(truth[said]))
    if truth.any():
        metrics["recall"] = float(np.mean(said[truth]))
    if (~truth).any():
        metrics["flagged"] = float(np.mean(said[~truth]))
    if truth.any() and (~truth).any():
        metrics["roc_auc"] = float(roc_auc_score(truth, scores))
        metrics["auc_basis"] = "family"
    elif (~truth).any() and reference_scores is not None:
        positives = np.asarray(reference_scores, float)
        positives = positives[np.isfinite(positives)]
        if positives.size:
            both = np.concatenate([positives, scores])
            labels = np.concatenate([np.ones(positives.size, bool), np.zeros(scores.size, bool)])
            metrics["roc_auc"] = float(roc_auc_score(labels, both))
            metrics["auc_basis"] = "reference"
    return metrics


def model_family_metrics(model, evaluation, *, reference=REFERENCE_FAMILY):
    """Every family's metrics under one model.

    Parameters
    ----------
    model : presence.PresenceModel
        The model (e.g. the shipped one).
    evaluation : dict
        Family name -> its measured frames (:func:`training.labelled_windows`'
        ``frames``).
    reference : str
        The family whose rippled frames the negative families are ranked against.

    Returns
    -------
    dict
        Family -> mode -> :func:`family_metrics`.
    """
    return {family: _scored(model, frames, evaluation.get(reference))
            for family, frames in evaluation.items()}


def leave_one_family_out(train, evaluation, *, regularisation=1.0,
                         reference=REFERENCE_FAMILY):
    """Each family scored by a model fitted on the training windows of the others.

    Parameters
    ----------
    train : dict
        :func:`training.labelled_windows` of the training set, with its ``groups``
        (the families of its windows).
    evaluation : dict
        Family name -> its measured evaluation frames.
    regularisation : float
        Inverse L2 strength ``C`` of the fits [-].
    reference : str
        The family whose rippled frames the negative families are ranked against
        (scored by the same left-one-out model).

    Returns
    -------
    dict
        Family -> mode -> :func:`family_metrics`, plus ``"windows"``: the training
        windows left out, per mode.
    """
    results = {}
    for family, frames in evaluation.items():
        modes = {}
        left_out = {}
        for mode in presence.MODES:
            features, labels = train["samples"][mode]
            keep = [group != family for group in train["groups"][mode]]
            kept_labels = [label for label, k in zip(labels, keep) if k]
            modes[mode] = classifier.fit_mode(
                [f for f, k in zip(features, keep) if k], kept_labels,
                regularisation=regularisation)
            left_out[mode] = len(keep) - sum(keep)
        model = presence.PresenceModel(modes=modes, version=f"without {family}",
                                       metadata={})
        results[family] = {**_scored(model, frames, evaluation.get(reference)),
                           "windows_left_out": left_out}
    return results


def _scored(model, frames, reference_frames):
    """mode -> family_metrics of frames under a model."""
    truth = [frame["ripple_present"] for frame in frames]
    out = {}
    for mode in presence.MODES:
        reference_scores = None
        if reference_frames is not None and not any(truth):
            reference = frame_scores(model, reference_frames, mode)
            rippled = np.array([f["ripple_present"] for f in reference_frames], bool)
            reference_scores = reference[rippled]
        out[mode] = family_metrics(truth, frame_scores(model, frames, mode),
                                   model.threshold(mode), reference_scores)
    return out
