"""The one-degree-of-freedom oscillator of the paper's spring-mass model.

The seesaw oscillator of the lab rig (and, in road mode, a vehicle's suspension) is a
mass on a spring and a damper, eq. (2) of Zheng et al.: ``M x'' + c x' + k x = F(t)``,
where ``F(t)`` is the reaction of the sand while the attachment touches it, eq. (3).

Here ``x`` is the height of the attachment's lowest point above the mean level of the
undisturbed surface, measured from the oscillator's static equilibrium. At ``x = 0``
the attachment just touches the level surface, so the paper's ``x - r`` (centre height
minus attachment radius) is this module's ``x`` and gravity is balanced by the spring
at equilibrium (the rig's counterweights set the oscillator "gently" on the sand). A
static preload can still be given as ``static_penetration_m``. See docs/MODEL.md.
"""

import math


def natural_frequency_hz(spring_n_per_m, mass_kg):
    """Natural frequency of the undamped oscillator, eq. (7).

    Parameters
    ----------
    spring_n_per_m : float
        Spring constant k [N/m].
    mass_kg : float
        Oscillator mass M [kg].

    Returns
    -------
    float
        f = sqrt(k / M) / (2 pi) [Hz].
    """
    return math.sqrt(spring_n_per_m / mass_kg) / (2.0 * math.pi)


def spring_constant_n_per_m(frequency_hz, mass_kg):
    """Spring constant giving a natural frequency, eq. (7) inverted.

    Parameters
    ----------
    frequency_hz : float
        Natural frequency f [Hz].
    mass_kg : float
        Oscillator mass M [kg].

    Returns
    -------
    float
        k = M (2 pi f)^2 [N/m].
    """
    return mass_kg * (2.0 * math.pi * frequency_hz) ** 2


def contact_force_n(surface_height_m, position_m, force_coefficient_n_per_m,
                    static_penetration_m=0.0):
    """Reaction force of the sand on the attachment, eq. (3).

    ``F = Â_S (z - x + r)`` while the attachment penetrates the surface, else 0
    (case 1 of the paper: free flight). With ``x`` measured as in this module,
    the paper's ``+ r`` becomes ``static_penetration_m``.

    Parameters
    ----------
    surface_height_m : float
        Sand height z under the attachment [m].
    position_m : float
        Attachment position x [m].
    force_coefficient_n_per_m : float
        Contact-force coefficient Â_S [N/m].
    static_penetration_m : float, optional
        Penetration of the attachment into level sand at equilibrium [m]; 0 means
        the oscillator rests just touching the surface.

    Returns
    -------
    float
        F(t) >= 0 [N].
    """
    penetration_m = surface_height_m - position_m + static_penetration_m
    if penetration_m <= 0.0:
        return 0.0
    return force_coefficient_n_per_m * penetration_m


def central_difference_coefficients(mass_kg, spring_n_per_m, damping_n_s_per_m, dt_s):
    """Coefficients of the central-difference form of eq. (2).

    The classical explicit scheme of structural dynamics,
    ``M (x+ - 2x + x-)/dt^2 + c (x+ - x-)/(2 dt) + k x = F``, solved for ``x+``:
    ``x+ = keep x + back x- + gain F``. Second order in dt; stable while
    ``omega dt < 2``.

    Parameters
    ----------
    mass_kg : float
        M [kg].
    spring_n_per_m : float
        k [N/m].
    damping_n_s_per_m : float
        c [N s/m].
    dt_s : float
        Time step [s].

    Returns
    -------
    keep, back : float
        Weights of x and of the previous x [-].
    gain : float
        Weight of the force [m/N].
    """
    half_damping = 0.5 * damping_n_s_per_m * dt_s
    inertia = mass_kg + half_damping
    keep = (2.0 * mass_kg - dt_s * dt_s * spring_n_per_m) / inertia
    back = -(mass_kg - half_damping) / inertia
    gain = dt_s * dt_s / inertia
    return keep, back, gain


def central_difference_step(position_m, previous_position_m, force_n, coefficients):
    """Advance eq. (2) by one step with the central-difference method.

    Parameters
    ----------
    position_m, previous_position_m : float
        x at this step and at the previous one [m].
    force_n : float
        Contact force at this step [N].
    coefficients : tuple of float
        ``(keep, back, gain)`` from :func:`central_difference_coefficients`.

    Returns
    -------
    float
        x at the next step [m].
    """
    keep, back, gain = coefficients
    return keep * position_m + back * previous_position_m + gain * force_n


def starting_previous_position_m(position_m, velocity_m_s, force_n, mass_kg,
                                 spring_n_per_m, damping_n_s_per_m, dt_s):
    """The fictitious x at step -1 that starts the central-difference scheme.

    Parameters
    ----------
    position_m : float
        Initial x [m].
    velocity_m_s : float
        Initial dx/dt [m/s].
    force_n : float
        Contact force at the start [N].
    mass_kg, spring_n_per_m, damping_n_s_per_m, dt_s : float
        M [kg], k [N/m], c [N s/m], dt [s].

    Returns
    -------
    float
        x(-dt) from the second-order Taylor expansion [m].
    """
    acceleration = (force_n - spring_n_per_m * position_m
                    - damping_n_s_per_m * velocity_m_s) / mass_kg
    return position_m - dt_s * velocity_m_s + 0.5 * dt_s * dt_s * acceleration
