"""Tests of corrugation.model.kernels: the fast kernel against the reference."""

import numpy as np
import pytest

from corrugation.model import kernels
from corrugation.model.parameters import TrackParameters
from corrugation.model.track import initial_profile_m


@pytest.mark.parametrize("overrides", [
    dict(), dict(frequency_hz=1.4, rpm=9.0), dict(frequency_hz=5.63, rpm=15.0),
    dict(deposit="behind"), dict(deposit="split"), dict(static_penetration_m=0.002),
    dict(deformation_offset_m=1e-5), dict(dt_s=0.005, rpm=7.6),
])
def test_fast_kernel_equals_reference(overrides):
    """On short runs the compiled kernel reproduces the plain-Python one exactly."""
    params = TrackParameters(duration_s=60.0).replace(**overrides)
    z0 = initial_profile_m(params)
    fast_history, fast_impacts = kernels.simulate_track_fast(z0, params)
    ref_history, ref_impacts = kernels.simulate_track_reference(z0, params)
    assert fast_history.shape == (params.revolutions, params.cells_per_revolution)
    np.testing.assert_allclose(fast_history, ref_history, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(fast_impacts, ref_impacts)
    assert fast_impacts.sum() > 0


def test_fast_kernel_leaves_its_input_alone(short_run):
    """The initial surface passed in is not modified."""
    z0 = initial_profile_m(short_run)
    copy = z0.copy()
    kernels.simulate_track_fast(z0, short_run)
    assert np.array_equal(z0, copy)
