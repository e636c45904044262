"""Tests of corrugation.pipeline.vision.training."""

import numpy as np
import pytest

from corrugation.pipeline.vision import scenes, training


def intervals(value):
    """A split range as a list of (low, high) intervals."""
    return [value] if isinstance(value, tuple) else value


@pytest.mark.parametrize("field", ["camera_height_m", "camera_pitch_deg",
                                   "horizontal_fov_deg", "ripple_wavelength_m", "overcast"])
def test_first_heldout_split_never_falls_in_the_core_ranges(field):
    """The first model's held-out conditions lie outside the core's ranges."""
    core = intervals(training.CORE[field])
    for spec in training.scene_specs("heldout", 60, 3):
        value = getattr(spec, field)
        if value is None:
            continue
        assert not any(low < value < high for low, high in core), (field, value)


def drawn_value(spec, field):
    """A spec's value of a recipe key (sun elevation and image size included)."""
    if field == "sun_elevation_deg":
        return scenes.solar_position(spec.hour, spec.day_of_year)[0]
    if field == "image_size_px":
        return (spec.image_width_px, spec.image_height_px)
    return getattr(spec, field)


def core_allows(field, value):
    """Whether the core family could have drawn ``value`` for ``field``."""
    if field not in training.CORE:
        return value == getattr(scenes.SceneSpec(), field)
    options = training.CORE[field]
    if field == "image_size_px":
        return tuple(value) in options
    options = options if isinstance(options, list) else [options]
    return any(option[0] <= value <= option[1] if isinstance(option, tuple)
               else value == option for option in options)


@pytest.mark.parametrize("family", [f for f in training.FAMILIES if f != "core"])
def test_a_familys_defining_factors_never_fall_in_the_core(family):
    """Every draw of a family's defining factors lies outside the core's ranges,
    so a model fitted without the family never saw those conditions."""
    factors = training.FAMILIES[family]["factors"]
    assert factors
    for spec in training.scene_specs(family, 25, 4):
        for field in factors:
            assert not core_allows(field, drawn_value(spec, field)), (family, field)


def test_core_draws_stay_in_the_core():
    """Core frames keep the sun at least 8 degrees up and the core's sizes."""
    for spec in training.scene_specs("core", 25, 4):
        assert drawn_value(spec, "sun_elevation_deg") >= 8.0 - 1e-6
        assert drawn_value(spec, "image_size_px") in training.CORE["image_size_px"]


def test_training_frames_are_shared_out_by_family():
    """The training split gives each family its share (largest remainder), and a
    family's frames do not depend on how many the others get."""
    drawn = training.draw_scenes("train", 200, 0)
    counts = {f: sum(1 for g, _ in drawn if g == f) for f in training.FAMILIES}
    assert sum(counts.values()) == 200
    total = sum(f["share"] for f in training.FAMILIES.values())
    for name, family in training.FAMILIES.items():
        assert abs(counts[name] - 200 * family["share"] / total) < 1
    fewer = training.draw_scenes("train", 100, 0)
    for family in training.FAMILIES:
        mine = [s for g, s in fewer if g == family]
        assert mine == [s for g, s in drawn if g == family][:len(mine)]


def test_evaluation_frames_never_share_a_snow_surface_with_training():
    """Frames drawn for evaluation have snow seeds apart from the training frames'."""
    train = {s.snow_texture_seed for s in training.scene_specs("train", 100, 0)}
    for family in ("core", "gravel"):
        seeds = {s.snow_texture_seed for s in training.scene_specs(family, 30, 0)}
        assert seeds.isdisjoint(train)
        assert min(seeds) >= training.EVALUATION_SEED_OFFSET


@pytest.mark.parametrize("elevation, day", [(2.0, 20), (7.0, 60), (15.0, 80)])
def test_afternoon_hour_puts_the_sun_at_the_asked_elevation(elevation, day):
    """The hour found by bisection gives the asked solar elevation, after noon."""
    hour = training.afternoon_hour(elevation, day)
    assert hour > 12.0
    assert scenes.solar_position(hour, day)[0] == pytest.approx(elevation, abs=1e-3)


def test_negative_families_have_no_ripples_and_positive_ones_both_kinds():
    """Look-alike families are all smooth; the others have frames of both kinds."""
    for name, family in training.FAMILIES.items():
        specs = training.scene_specs(name, 30, 2)
        rippled = sum(bool(s.ripple_wavelength_m) for s in specs)
        if family["rippled_share"] == 0:
            assert rippled == 0, name
        else:
            assert 0 < rippled < 30, name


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
    """Rendered frames give labelled windows in both modes, each with its frame's
    family, plus smooth paving windows."""
    drawn = training.draw_scenes("core", 4, 0, image_size_px=(640, 480))
    labelled = training.labelled_windows([s for _, s in drawn], workers=1,
                                         families=[f for f, _ in drawn])
    for mode in ("calibrated", "uncalibrated"):
        features, labels = labelled["samples"][mode]
        groups = labelled["groups"][mode]
        assert len(features) == len(labels) == len(groups) > 0
        assert labels.count(False) >= 1
        assert set(groups) == {"core", "paving-flat"}
        assert all(not label for label, g in zip(labels, groups) if g == "paving-flat")
    assert len(labelled["frames"]) == 4
    assert {frame["family"] for frame in labelled["frames"]} == {"core"}


@pytest.mark.parametrize("seed", range(6))
def test_paving_textures_are_periodic_grey_images(seed):
    """Procedural paving is a 480 x 640 uint8 image with a strong regular pattern."""
    image = training.paving_texture(np.random.default_rng(seed))
    assert image.shape == (480, 640) and image.dtype == np.uint8
    assert image.std() > 5
