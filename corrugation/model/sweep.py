"""Parameter sweeps: many lab-track runs on all cores."""

import itertools

from corrugation.model.parameters import TrackParameters
from corrugation.model.track import simulate
from corrugation.parallel import ordered_map


def sweep_parameters(base=None, **axes):
    """Every combination of the values given for some parameters.

    Parameters
    ----------
    base : TrackParameters, optional
        Values of the parameters not swept (default: Table 2).
    **axes : iterable
        For each swept field of :class:`TrackParameters` (or ``frequency_hz``,
        which sets the spring through eq. 7), the values to take.

    Returns
    -------
    list of TrackParameters
        In the order of :func:`itertools.product` over the axes as given.

    Examples
    --------
    >>> runs = sweep_parameters(rpm=[9, 12], frequency_hz=[2.0, 3.0], seed=range(3))
    >>> len(runs)
    12
    """
    base = base or TrackParameters()
    names = list(axes)
    return [base.replace(**dict(zip(names, values)))
            for values in itertools.product(*(list(axes[n]) for n in names))]


def _summarize(params):
    return simulate(params).summary


def run_sweep(parameters, workers=None, progress=None):
    """Run many simulations and summarise each, on several threads.

    The compiled kernel releases the GIL, so threads share the cores without
    copying parameters or results between processes. Histories are dropped as
    soon as each run is summarised, so memory stays flat for long sweeps.

    Parameters
    ----------
    parameters : iterable of TrackParameters
        The runs.
    workers : int, optional
        Threads; default: the number of cores.
    progress : callable, optional
        Called as ``progress(done, total)`` after each run.

    Returns
    -------
    list of dict
        :attr:`TrackSimulation.summary` of each run, in input order.
    """
    return ordered_map(_summarize, parameters, workers=workers, progress=progress)
