"""Time-stepping kernels of the lab-track model: a fast one and a reference one.

Both run the same algorithm, one step per cell of track travel:

1. the contact cell is ``step % cells`` (the track turns under the attachment);
2. the contact force follows from the penetration, eq. (3);
3. the sand at the contact cell is pressed down by eq. (4) and moved aside (Fig. 10),
   within the height limit of eq. (5);
4. the oscillator, eq. (2), advances by the central-difference method;
5. at the end of every revolution the surface is recorded, with the number of
   impacts (contact onsets after free flight) during that revolution.

:func:`simulate_track_reference` is written plainly from the functions of
:mod:`oscillator` and :mod:`surface`; :func:`simulate_track_fast` is the same loop
fused and compiled with numba (cached on disk, released from the GIL so that sweeps
can run on several threads). Tests hold the two equal.
"""

import numba
import numpy as np

from corrugation.model import oscillator, surface



def _kernel_arguments(params):
    # Whole revolutions only: a trailing part revolution would never be recorded.
    return (params.revolutions * params.cells_per_revolution, params.mass_kg, params.spring_n_per_m,
            params.damping_n_s_per_m, params.force_coefficient_n_per_m,
            params.deformation_coefficient_n_per_m, params.deformation_offset_m,
            params.static_penetration_m, params.height_limit_m, params.dt_s)


def simulate_track_reference(initial_surface_m, params):
    """Run the model step by step in plain Python (slow, for checking).

    Parameters
    ----------
    initial_surface_m : numpy.ndarray
        Heights of one revolution [m].
    params : TrackParameters
        The run's parameters.

    Returns
    -------
    history : numpy.ndarray
        Surface at the end of each revolution, shape (revolutions, cells) [m].
    impacts : numpy.ndarray
        Impacts in each revolution, shape (revolutions,).
    """
    (steps, mass, spring, damping, force_coef, deform_coef, deform_offset,
     static_pen, limit, dt) = _kernel_arguments(params)
    z = [float(v) for v in initial_surface_m]
    cells = len(z)
    history = []
    impacts = []
    impacts_this_revolution = 0
    in_contact = False
    x = 0.0
    force = oscillator.contact_force_n(z[0], x, force_coef, static_pen)
    x_prev = oscillator.starting_previous_position_m(
        x, 0.0, force, mass, spring, damping, dt)
    coefficients = oscillator.central_difference_coefficients(mass, spring, damping, dt)
    for step in range(steps):
        cell = step % cells
        force = oscillator.contact_force_n(z[cell], x, force_coef, static_pen)
        if force > 0.0 and not in_contact:
            impacts_this_revolution += 1
        in_contact = force > 0.0
        if force > 0.0:
            depth = surface.deformation_m(force, deform_coef, deform_offset)
            surface.press(z, cell, depth, limit, params.deposit)
        x, x_prev = oscillator.central_difference_step(x, x_prev, force, coefficients), x
        if (step + 1) % cells == 0:
            history.append(list(z))
            impacts.append(impacts_this_revolution)
            impacts_this_revolution = 0
    return np.array(history, dtype=float), np.array(impacts, dtype=np.int64)


# error_model="numpy": no zero-division checks inside the loop (the divisors are
# validated positive in TrackParameters).
_jit = numba.njit(cache=True, nogil=True, error_model="numpy")
# Compiled copies of the reference's own formulas, so both kernels share one source.
_coefficients = _jit(oscillator.central_difference_coefficients)
_starting_previous_position = _jit(oscillator.starting_previous_position_m)


# The spills walk over full cells without a wrap test per cell: the walk is the
# kernel's inner loop on saturated crests. At most two passes: the mean height is
# below the limit, so a revolution always has room (see surface.press).
@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _spill_ahead(z, cell, volume, limit):
    cells = z.size
    for _ in range(2):
        while cell < cells:
            room = limit - z[cell]
            if room >= volume:
                z[cell] += volume
                return
            if room > 0.0:
                z[cell] += room
                volume -= room
            cell += 1
        cell = 0


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _spill_behind(z, cell, volume, limit):
    for _ in range(2):
        while cell >= 0:
            room = limit - z[cell]
            if room >= volume:
                z[cell] += volume
                return
            if room > 0.0:
                z[cell] += room
                volume -= room
            cell -= 1
        cell = z.size - 1


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _track_loop(z, steps, mass, spring, damping, force_coef, deform_coef,
                  deform_offset, static_pen, limit, dt, deposit_code):
    cells = z.size
    history = np.empty((steps // cells, cells))
    impacts = np.zeros(steps // cells, dtype=np.int64)
    revolution_impacts = 0
    in_contact = False
    keep, back, gain = _coefficients(mass, spring, damping, dt)
    compliance = 1.0 / deform_coef
    x = 0.0
    penetration = z[0] - x + static_pen
    force = force_coef * penetration if penetration > 0.0 else 0.0
    x_prev = _starting_previous_position(x, 0.0, force, mass, spring, damping, dt)
    cell = 0
    revolution = 0
    # Terms that only add an exact zero (a zero static penetration, the force in
    # free flight) are skipped: that shortens the step-to-step dependency chain
    # without changing a single bit of the result.
    for _ in range(steps):
        penetration = z[cell] - x
        if static_pen:
            penetration += static_pen
        if penetration > 0.0:
            if not in_contact:
                revolution_impacts += 1
            in_contact = True
            force = force_coef * penetration
            depth = force * compliance
            if deform_offset:
                depth += deform_offset
            floor = z[cell] + limit
            if depth > floor:
                depth = floor
            if depth > 0.0:
                z[cell] -= depth
                if deposit_code == 0:
                    _spill_ahead(z, cell + 1, depth, limit)
                elif deposit_code == 1:
                    _spill_behind(z, cell - 1, depth, limit)
                else:
                    _spill_ahead(z, cell + 1, 0.5 * depth, limit)
                    _spill_behind(z, cell - 1, 0.5 * depth, limit)
            x_next = keep * x + back * x_prev + gain * force
        else:
            in_contact = False
            x_next = keep * x + back * x_prev
        x_prev = x
        x = x_next
        cell += 1
        if cell == cells:
            history[revolution] = z
            impacts[revolution] = revolution_impacts
            revolution_impacts = 0
            revolution += 1
            cell = 0
    return history, impacts


# One compiled loop per deposit mode, each with its mode a constant: a run-time
# test of the mode inside the contact branch costs a quarter of the speed.
@_jit
def _track_kernel_ahead(z, steps, mass, spring, damping, force_coef, deform_coef,
                        deform_offset, static_pen, limit, dt):
    return _track_loop(z, steps, mass, spring, damping, force_coef, deform_coef,
                       deform_offset, static_pen, limit, dt, 0)


@_jit
def _track_kernel_behind(z, steps, mass, spring, damping, force_coef, deform_coef,
                         deform_offset, static_pen, limit, dt):
    return _track_loop(z, steps, mass, spring, damping, force_coef, deform_coef,
                       deform_offset, static_pen, limit, dt, 1)


@_jit
def _track_kernel_split(z, steps, mass, spring, damping, force_coef, deform_coef,
                        deform_offset, static_pen, limit, dt):
    return _track_loop(z, steps, mass, spring, damping, force_coef, deform_coef,
                       deform_offset, static_pen, limit, dt, 2)


_TRACK_KERNELS = {"ahead": _track_kernel_ahead, "behind": _track_kernel_behind,
                  "split": _track_kernel_split}


def simulate_track_fast(initial_surface_m, params):
    """Run the model with the compiled kernel.

    Parameters
    ----------
    initial_surface_m : numpy.ndarray
        Heights of one revolution [m].
    params : TrackParameters
        The run's parameters.

    Returns
    -------
    history : numpy.ndarray
        Surface at the end of each revolution, shape (revolutions, cells) [m].
    impacts : numpy.ndarray
        Impacts in each revolution, shape (revolutions,).
    """
    z = np.array(initial_surface_m, dtype=np.float64)
    return _TRACK_KERNELS[params.deposit](z, *_kernel_arguments(params))
