"""The ripple-presence model: features of a road window -> probability of ripples.

A logistic regression over the standardised, transformed features of
:func:`features.ripple_features` (:data:`MODEL_FEATURES`), one per analysis mode
("calibrated": metric top views; "uncalibrated": the default road region), fitted on
labelled frames by :func:`classifier.fit_presence_model` (command line:
``corrugation train-detector``). Scoring needs NumPy only: the detector does not
import scikit-learn.

Why a linear model: the features were designed so that each says "ripples" in one
direction (a narrow spectral peak, a strong autocorrelation, crests across the road,
no periodicity off the ripple line, weak harmonics), so a monotone combination is
what is needed. The weights are constrained to those signs (the scikit-learn
estimator :class:`classifier.SignedLogisticRegression`): the
features are correlated, and an unconstrained fit gives some of them the wrong sign,
which fits the training frames and fails on other cameras. The weights can be read,
a few hundred frames cannot overfit them, and they are stored as plain numbers. The model file is JSON, not a pickle, so loading a
model file never runs code from it.

The model file (``corrugation/data/models/ripple-presence-v*.json``) holds
``format`` (:data:`FORMAT`), ``version``, ``created``, ``features`` (names and
transforms), per mode the standardisation (``mean``, ``scale``), ``coef``,
``intercept`` and ``threshold``, the training ``metrics`` (cross-validated), and
``recipe``: how the training frames were made (renderer spec ranges, counts, seeds),
so the file can be rebuilt bit for bit with the same library versions. A file's
features may be any of :data:`MODEL_FEATURES` (a model is scored on its own): a site
model fitted before ``crest_coherence`` and ``train_extent`` existed still loads.
"""

import dataclasses
import importlib.resources
import json
import math
import pathlib

import numpy as np

#: Identifies the model-file format.
FORMAT = "corrugation-ripple-presence"
#: Model file shipped with the package (relative to ``corrugation/data``).
SHIPPED_MODEL = "models/ripple-presence-v1.json"
#: The analysis modes a model file must cover.
MODES = ("calibrated", "uncalibrated")
#: Features the model reads: (transform, low clip, high clip, sign). log10 for ratios
#: spanning decades; the clip keeps an infinite ratio (no energy across the road)
#: finite; the sign says which way the feature speaks for ripples (+1 a cue, -1 a
#: veto, see features.py) and constrains its weight. Left out: ``ripple_count``, which
#: would tie presence to the training wavelengths, and ``band_energy``, which depends
#: on the band's width and the view's pixel size (on the held-out split the model
#: without it has a higher ROC AUC, 0.935 against 0.926). ``crest_coherence`` and
#: ``train_extent`` came with the scene families: docs/DETECTOR.md has the held-out
#: family metrics of the model with them (2.0.0) beside the first model's.
MODEL_FEATURES = {
    "peak_to_background": ("log10", -1.0, 5.0, 1),
    "autocorrelation": ("identity", -1.0, 1.0, 1),
    "strip_agreement": ("identity", 0.0, 1.0, 1),
    "crest_coherence": ("identity", 0.0, 1.0, 1),
    "train_extent": ("identity", 0.0, 1.0, 1),
    "orientation_ratio": ("log10", -3.0, 3.0, 1),
    "cross_periodicity": ("log10", 0.0, 5.0, -1),
    "harmonicity": ("identity", 0.0, 3.0, -1),
}
#: Default probability from which a window counts as rippled.
DEFAULT_THRESHOLD = 0.5


def feature_vector(features, spec=None):
    """The transformed features of one window, as float64.

    ``spec`` is a model's features (name -> (transform, low, high, sign)); default
    :data:`MODEL_FEATURES`.
    """
    values = []
    for name, (transform, low, high, _) in (MODEL_FEATURES if spec is None else spec).items():
        value = float(features[name])
        if transform == "log10":
            value = math.log10(value) if value > 0 else low
        values.append(min(max(value, low), high) if math.isfinite(value) else
                      (high if value > 0 else low))
    return np.array(values)


@dataclasses.dataclass(frozen=True)
class PresenceModel:
    """A fitted presence model (see the module docstring for the file layout)."""

    modes: dict
    version: str
    metadata: dict
    features: dict = dataclasses.field(default_factory=lambda: dict(MODEL_FEATURES))

    def score(self, features, mode):
        """Probability [0, 1] that a window with these features shows ripples."""
        return probability(self._mode(mode), feature_vector(features, self.features))

    def threshold(self, mode):
        """Lowest score taken as ripples in this mode."""
        return float(self._mode(mode)["threshold"])

    def _mode(self, mode):
        if mode not in self.modes:
            raise ValueError(f"the presence model has no {mode!r} mode"
                             f" (it has {', '.join(self.modes)})")
        return self.modes[mode]

    def to_json(self):
        """The model file's content (a dict)."""
        return {"format": FORMAT, "version": self.version, **self.metadata,
                "features": {name: list(spec) for name, spec in self.features.items()},
                "modes": {mode: {key: (value.tolist() if isinstance(value, np.ndarray)
                                       else value)
                                 for key, value in params.items()}
                          for mode, params in self.modes.items()}}


def load_model(path):
    """Read a model file.

    Parameters
    ----------
    path : str or pathlib.Path
        A JSON model file written by :func:`save_model`.

    Returns
    -------
    PresenceModel

    Raises
    ------
    ValueError
        If the file is not a presence model of this format or its features differ
        from :data:`MODEL_FEATURES`.
    """
    path = pathlib.Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a readable model file: {exc}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{path}: not a {FORMAT} model file")
    spec = data.get("features", {})
    names = list(spec) if isinstance(spec, dict) else []
    if not names or any(name not in MODEL_FEATURES for name in names):
        raise ValueError(f"{path}: model features {names} differ from this version's"
                         f" {list(MODEL_FEATURES)}: retrain with corrugation train-detector")
    try:
        spec = {name: _feature_spec(spec[name]) for name in names}
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: model features are malformed: {exc}") from None
    modes = {}
    n = len(names)
    for mode, params in data.get("modes", {}).items():
        try:
            parsed = {"mean": np.array(params["mean"], float),
                      "scale": np.array(params["scale"], float),
                      "coef": np.array(params["coef"], float),
                      "intercept": float(params["intercept"]),
                      "threshold": float(params.get("threshold", DEFAULT_THRESHOLD))}
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{path}: mode {mode!r} is malformed: {exc}") from None
        if any(parsed[k].shape != (n,) for k in ("mean", "scale", "coef")) or not (
                np.all(parsed["scale"] > 0) and all(np.isfinite(parsed[k]).all()
                                                    for k in ("mean", "coef"))):
            raise ValueError(f"{path}: mode {mode!r} has bad coefficients")
        modes[mode] = parsed
    missing = [mode for mode in MODES if mode not in modes]
    if missing:
        raise ValueError(f"{path}: the model lacks the mode(s) {', '.join(missing)}")
    metadata = {key: data[key] for key in ("created", "metrics", "recipe") if key in data}
    return PresenceModel(modes=modes, version=str(data.get("version", "?")),
                         metadata=metadata, features=spec)


def _feature_spec(entry):
    """A model file's (transform, low, high, sign) of one feature, checked."""
    transform, low, high, sign = entry
    if transform not in ("log10", "identity") or sign not in (-1, 0, 1) or not (
            math.isfinite(low) and math.isfinite(high) and low < high):
        raise ValueError(f"bad feature entry {entry!r}")
    return (transform, float(low), float(high), int(sign))


def save_model(model, path):
    """Write a model file (JSON)."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(model.to_json(), indent=1) + "\n", encoding="utf-8")


_DEFAULT = {}


def default_model():
    """The shipped model (:data:`SHIPPED_MODEL`), read once."""
    if "model" not in _DEFAULT:
        path = importlib.resources.files("corrugation") / "data" / SHIPPED_MODEL
        _DEFAULT["model"] = load_model(pathlib.Path(str(path)))
    return _DEFAULT["model"]


def probability(params, x):
    """Logistic probability of one transformed feature vector under a mode's parameters."""
    logit = float((x - params["mean"]) / params["scale"] @ params["coef"] + params["intercept"])
    return 1.0 / (1.0 + math.exp(-logit)) if logit > -700 else 0.0
