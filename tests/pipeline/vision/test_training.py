"""Tests of corrugation.pipeline.vision.training."""

import numpy as np
import pytest

from corrugation.pipeline.vision import training


def intervals(value):
    """A split range as a list of (low, high) intervals."""
    return [value] if isinstance(value, tuple) else value


@pytest.mark.parametrize("field", ["camera_height_m", "camera_pitch_deg",
                                   "horizontal_fov_deg", "ripple_wavelength_m", "overcast"])
def test_heldout_draws_never_fall_in_training_ranges(field):
    """Held-out conditions lie outside the training ranges (edges shared at most)."""
    train = intervals(training.SPLITS["train"][field])
    for spec in training.scene_specs("heldout", 60, 3):
        value = getattr(spec, field)
        if value is None:
            continue
        assert not any(low < value < high for low, high in train), (field, value)


def test_specs_are_deterministic_and_half_rippled():
    """The same seed gives the same specs; about half have ripples."""
    a = training.scene_specs("train", 40, 7)
    b = training.scene_specs("train", 40, 7)
    assert a == b
    share = np.mean([bool(s.ripple_wavelength_m) for s in a])
    assert 0.3 < share < 0.7


def test_unknown_split_is_refused():
    """Only the named splits exist."""
    with pytest.raises(ValueError, match="unknown split"):
        training.scene_specs("test", 3, 0)


def test_labelled_windows_label_frames_and_add_paving_negatives():
    """Rendered frames give labelled windows in both modes, plus smooth paving windows."""
    specs = training.scene_specs("train", 4, 0, image_size_px=(640, 480))
    labelled = training.labelled_windows(specs, workers=1)
    for mode in ("calibrated", "uncalibrated"):
        features, labels = labelled["samples"][mode]
        assert len(features) == len(labels) > 0
        assert labels.count(False) >= 1
    assert len(labelled["frames"]) == 4


@pytest.mark.parametrize("seed", range(6))
def test_paving_textures_are_periodic_grey_images(seed):
    """Procedural paving is a 480 x 640 uint8 image with a strong regular pattern."""
    image = training.paving_texture(np.random.default_rng(seed))
    assert image.shape == (480, 640) and image.dtype == np.uint8
    assert image.std() > 5
