"""The wave number against natural frequency power law, eq. (8)."""

import numpy as np

#: The paper's fits of eq. (8), ``n = alpha f^beta``, by track speed [rpm]
#: (Zheng et al., "Results and discussion", f between about 1 and 5.6 Hz).
PAPER_FITS = {
    9: {"alpha": 10.5170, "beta": 0.8664},
    12: {"alpha": 8.0985, "beta": 0.8491},
    15: {"alpha": 6.2785, "beta": 0.8748},
}


def wave_number_power_law(frequency_hz, alpha, beta):
    """Wave number from natural frequency, eq. (8): ``n = alpha f^beta``.

    Parameters
    ----------
    frequency_hz : float or array_like
        Natural frequency f [Hz].
    alpha : float
        Prefactor [waves per revolution at 1 Hz].
    beta : float
        Exponent [-].

    Returns
    -------
    float or numpy.ndarray
        n [waves per revolution].
    """
    return alpha * np.asarray(frequency_hz, dtype=float) ** beta


def fit_power_law(frequency_hz, wave_number):
    """Least-squares fit of eq. (8) in log-log space.

    Parameters
    ----------
    frequency_hz : array_like
        Natural frequencies f [Hz], at least two distinct.
    wave_number : array_like
        Wave numbers n > 0 [-].

    Returns
    -------
    dict
        ``alpha``, ``beta`` and ``r2`` (coefficient of determination in log space).
    """
    f = np.asarray(frequency_hz, dtype=float)
    n = np.asarray(wave_number, dtype=float)
    if f.size != n.size or np.unique(f).size < 2:
        raise ValueError("a power-law fit needs wave numbers at two or more frequencies")
    if np.any(f <= 0) or np.any(n <= 0):
        raise ValueError("a power-law fit needs positive frequencies and wave numbers")
    x, y = np.log(f), np.log(n)
    beta, log_alpha = np.polyfit(x, y, 1)
    residual = y - (log_alpha + beta * x)
    total = np.sum((y - y.mean()) ** 2)
    r2 = 1.0 - np.sum(residual ** 2) / total if total > 0 else 1.0
    return {"alpha": float(np.exp(log_alpha)), "beta": float(beta), "r2": float(r2)}
