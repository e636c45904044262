"""Tests of corrugation.model.oscillator."""

import math

import pytest

from corrugation.model import oscillator


@pytest.mark.parametrize("spring, frequency", [
    (25.0, 2.52), (50.0, 3.56), (75.0, 4.36), (100.0, 5.03),
])
def test_natural_frequency_matches_table2(spring, frequency):
    """Table 2's springs on the 0.1 kg oscillator give its natural frequencies (eq. 7)."""
    assert oscillator.natural_frequency_hz(spring, 0.1) == pytest.approx(frequency, abs=0.006)


@pytest.mark.parametrize("frequency", [1.4, 2.52, 5.63])
def test_spring_constant_inverts_eq7(frequency):
    """spring_constant_n_per_m is the inverse of natural_frequency_hz."""
    k = oscillator.spring_constant_n_per_m(frequency, 0.1)
    assert oscillator.natural_frequency_hz(k, 0.1) == pytest.approx(frequency, rel=1e-12)


def test_contact_force_is_zero_in_flight_and_linear_in_contact():
    """Eq. 3: no force above the surface, Â_S times the penetration below it."""
    assert oscillator.contact_force_n(0.0, 0.001, 200.0) == 0.0
    assert oscillator.contact_force_n(0.0, 0.0, 200.0) == 0.0
    assert oscillator.contact_force_n(0.002, 0.0, 200.0) == pytest.approx(0.4)
    assert oscillator.contact_force_n(0.0, 0.0, 200.0, static_penetration_m=0.001) == \
        pytest.approx(0.2)


def _free_run(mass, spring, damping, dt, steps, x0=0.01):
    coefficients = oscillator.central_difference_coefficients(mass, spring, damping, dt)
    x_prev = oscillator.starting_previous_position_m(x0, 0.0, 0.0, mass, spring, damping, dt)
    x, xs = x0, [x0]
    for _ in range(steps):
        x, x_prev = oscillator.central_difference_step(x, x_prev, 0.0, coefficients), x
        xs.append(x)
    return xs


def test_central_difference_keeps_the_free_period():
    """Undamped, the scheme oscillates at f to within 0.5 % at dt = 0.01 s, 2.52 Hz."""
    xs = _free_run(0.1, 25.0, 0.0, 0.01, 4000)
    ups = [i for i in range(1, len(xs)) if xs[i - 1] < 0 <= xs[i]]
    period = (ups[-1] - ups[0]) * 0.01 / (len(ups) - 1)
    assert 1.0 / period == pytest.approx(oscillator.natural_frequency_hz(25.0, 0.1), rel=5e-3)
    assert max(xs) == pytest.approx(0.01, rel=1e-3)  # no numerical damping


def test_central_difference_damps_at_c_over_2m():
    """With damping the amplitude decays as exp(-c t / 2M)."""
    mass, damping, dt = 0.1, 0.1, 0.001
    xs = _free_run(mass, 25.0, damping, dt, 4000)
    peaks = [i for i in range(1, len(xs) - 1) if xs[i - 1] < xs[i] >= xs[i + 1]]
    t = peaks[-1] * dt
    assert xs[peaks[-1]] / 0.01 == pytest.approx(math.exp(-damping * t / (2 * mass)), rel=0.01)
