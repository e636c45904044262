"""Tests of corrugation.plots: each figure is a readable PNG drawn from the model's results."""

import matplotlib.image
import numpy as np
import pytest

from corrugation import plots
from corrugation.model import profile, reproduction, rig
from corrugation.model.parameters import TrackParameters
from corrugation.model.track import simulate

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: Short runs keep each test well under a second once the kernels are compiled.
SHORT = TrackParameters(duration_s=20.0)


def read_png(path):
    """The PNG at ``path`` as an RGBA array, checked to be a drawn figure."""
    with open(path, "rb") as handle:
        assert handle.read(8) == PNG_SIGNATURE
    image = matplotlib.image.imread(path)
    height, width = image.shape[:2]
    assert 300 <= width <= 4000 and 200 <= height <= 4000
    assert image[..., :3].std() > 0.01, "a blank figure"
    return image


@pytest.fixture(scope="module")
def runs():
    """Two short simulations at the paper's 2.52 and 4.36 Hz."""
    return [simulate(SHORT.replace(frequency_hz=f)) for f in (2.52, 4.36)]


@pytest.mark.parametrize("count", [1, 2])
def test_profiles_figure(tmp_path, runs, count):
    """Fig. 12: one panel per run, so more runs draw a taller image."""
    path = plots.profiles_figure(runs[:count], tmp_path / "fig12.png")
    assert path == tmp_path / "fig12.png"
    image = read_png(path)
    if count == 2:
        single = read_png(plots.profiles_figure(runs[:1], tmp_path / "one.png"))
        assert image.shape[0] > single.shape[0] and image.shape[1] == single.shape[1]


@pytest.mark.parametrize("count", [1, 2])
def test_running_spectra_figure(tmp_path, runs, count):
    """Fig. 13: one panel per run side by side, so more runs draw a wider image."""
    image = read_png(plots.running_spectra_figure(runs[:count], tmp_path / "fig13.png"))
    if count == 2:
        single = read_png(plots.running_spectra_figure(runs[:1], tmp_path / "one.png"))
        assert image.shape[1] > single.shape[1]


def test_wave_number_figure(tmp_path):
    """Fig. 14 of a small reproduction (one seed, three frequencies, one speed)."""
    rep = reproduction.reproduce(seeds=1, frequencies_hz=(2.52, 3.56, 4.36),
                                 speeds_rpm=(12.0,), base=SHORT, workers=1)
    read_png(plots.wave_number_figure(rep, tmp_path / "fig14.png"))


@pytest.mark.parametrize("with_simulation", [False, True])
def test_record_figure(tmp_path, runs, with_simulation):
    """Fig. 11: a record's running spectrum (an offset removed), beside a
    simulation's when given, which widens the figure."""
    record = runs[0].history_m + 0.05  # a laser's offset
    length = runs[0].parameters.circumference_m
    path = plots.record_figure(record, length, "record", tmp_path / "fig11.png",
                               runs[0] if with_simulation else None)
    image = read_png(path)
    if with_simulation:
        alone = read_png(plots.record_figure(record, length, "record", tmp_path / "a.png"))
        assert image.shape[1] > alone.shape[1]


def test_rig_validation_figure(tmp_path):
    """The rig series beside the model at two speeds (one seed, three passes)."""
    rows = [{"speed_m_s": v, "wheel_mass_kg": 1.2, "bed_density_kg_m3": 1740.0,
             "track_length_m": 4.46, "rms_pass5_mm": 0.2, "rms_pass80_mm": 1.0,
             "crest_trough_pass80_mm": 4.0, "wavelength_pass80_m": 1.15 * v ** 2 / 9.80665}
            for v in (1.3, 2.0)]
    comparison = rig.compare_with_series(rows, seeds=(0,), passes=3)
    read_png(plots.rig_validation_figure(comparison, tmp_path / "rig.png"))


@pytest.mark.parametrize("amplitude_m", [0.01, 0.0])
def test_road_profile_figure(tmp_path, amplitude_m):
    """A measured road profile with gaps, with ripples of 0.5 m and without."""
    rng = np.random.default_rng(0)
    distance = np.arange(0.0, 40.0, 0.02)
    height = (0.002 * distance + amplitude_m * np.sin(2 * np.pi * distance / 0.5)
              + 1e-4 * rng.standard_normal(distance.size))
    height[100:110] = np.nan  # a gap shows as a break
    grid, grid_height = profile.resample_evenly(distance, height)
    measure = profile.measure_profile(grid_height, float(grid[1] - grid[0]), periodic=False)
    assert measure.has_ripples == (amplitude_m > 0)
    read_png(plots.road_profile_figure(distance, height, grid, grid_height, measure,
                                       "road", tmp_path / "road.png"))
