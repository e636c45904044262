"""Tests of corrugation.model.powerlaw."""

import numpy as np
import pytest

from corrugation.model import powerlaw


@pytest.mark.parametrize("rpm", [9, 12, 15])
def test_fit_recovers_the_papers_laws(rpm):
    """Fitting points drawn from the paper's eq. 8 returns its alpha and beta."""
    paper = powerlaw.PAPER_FITS[rpm]
    f = np.array([1.4, 2.0, 2.52, 3.56, 5.63])
    fit = powerlaw.fit_power_law(f, powerlaw.wave_number_power_law(f, **paper))
    assert fit["alpha"] == pytest.approx(paper["alpha"], rel=1e-9)
    assert fit["beta"] == pytest.approx(paper["beta"], rel=1e-9)
    assert fit["r2"] == pytest.approx(1.0)


def test_papers_law_at_table2():
    """At 12 rpm and 2.52 Hz the paper's fit gives about 17.8 waves."""
    assert powerlaw.wave_number_power_law(2.52, **powerlaw.PAPER_FITS[12]) == \
        pytest.approx(17.75, abs=0.01)


@pytest.mark.parametrize("f, n", [([2.0], [10]), ([2.0, 2.0], [10, 11]),
                                  ([1.0, 2.0], [0, 5])])
def test_fit_refuses_degenerate_input(f, n):
    """One frequency, or a zero wave number, cannot be fitted in log space."""
    with pytest.raises(ValueError):
        powerlaw.fit_power_law(f, n)
