"""Lab-track mode: the seesaw oscillator over the rotating sand track."""

import dataclasses
import functools

import numpy as np

from corrugation.model import kernels, pattern, surface
from corrugation.model.parameters import TrackParameters

KERNELS = {"fast": kernels.simulate_track_fast,
           "reference": kernels.simulate_track_reference}


@dataclasses.dataclass
class TrackSimulation:
    """One run of the rotating-track model and what it produced.

    Attributes
    ----------
    parameters : TrackParameters
        The run's parameters.
    initial_profile_m : numpy.ndarray
        Surface before the first step, one revolution [m].
    history_m : numpy.ndarray
        Surface at the end of each revolution, shape (revolutions, cells) [m].
    impacts_per_revolution : numpy.ndarray
        Impacts of the attachment on the sand (contact onsets) in each revolution.
    """

    parameters: TrackParameters
    initial_profile_m: np.ndarray
    history_m: np.ndarray
    impacts_per_revolution: np.ndarray

    @property
    def position_m(self):
        """Arc length of each cell along the track [m]."""
        p = self.parameters
        return np.arange(p.cells_per_revolution) * p.cell_length_m

    @property
    def final_profile_m(self):
        """Surface after the last revolution [m]."""
        return self.history_m[-1]

    @property
    def volume_drift_m2(self):
        """Sand gained (+) or lost (-) per metre of track width [m^2]."""
        cell = self.parameters.cell_length_m
        return float((self.final_profile_m.sum() - self.initial_profile_m.sum()) * cell)

    @functools.cached_property
    def summary(self):
        """Pattern summary of :func:`pattern.summarize_history`, plus volume drift."""
        p = self.parameters
        out = pattern.summarize_history(
            self.history_m, p.circumference_m, p.revolution_period_s)
        out["volume_drift_m2"] = self.volume_drift_m2
        impacts = int(self.impacts_per_revolution[-1])
        out["impacts_per_revolution"] = impacts
        # About 1 when each impact builds one ripple; about 2 on the branch where
        # each bounce leaves two crests (docs/MODEL.md, "Two branches").
        out["ripples_per_impact"] = out["wave_number"] / impacts if impacts else None
        return out

    def to_dict(self):
        """JSON-ready: parameters, the summary and the final profile."""
        return {"parameters": self.parameters.as_dict(), **self.summary,
                "final_profile_m": self.final_profile_m.tolist()}


def initial_profile_m(params):
    """The initial surface of a run: eq. (6) plus the seeded noise [m]."""
    return surface.initial_surface_m(
        params.cells_per_revolution, params.track_radius_m,
        amplitude_m=params.initial_amplitude_m,
        wave_number=params.initial_wave_number, noise_m=params.noise_m,
        seed=params.seed, height_limit=params.height_limit_m)


def simulate(params=None, kernel="fast"):
    """Run the rotating-track model.

    Parameters
    ----------
    params : TrackParameters, optional
        Defaults to Table 2 (12 rpm, 2.52 Hz).
    kernel : {"fast", "reference"}
        The compiled kernel, or the plain-Python one it is checked against.

    Returns
    -------
    TrackSimulation
    """
    params = params or TrackParameters()
    try:
        run = KERNELS[kernel]
    except KeyError:
        raise ValueError(f"kernel must be one of {', '.join(KERNELS)}, not {kernel!r}")
    z0 = initial_profile_m(params)
    return TrackSimulation(params, z0, *run(z0, params))
