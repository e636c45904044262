"""Tests of corrugation.model.ensemble: Latin hypercube snow ensembles."""

import numpy as np
import pytest

from corrugation.model import ensemble, fleet, road


def test_latin_hypercube_fills_every_stratum_once():
    """Each coordinate has one point in each of the n strata."""
    sample = ensemble.latin_hypercube(50, 3, seed=2)
    for column in sample.T:
        assert sorted(np.floor(column * 50).astype(int)) == list(range(50))


def test_snow_members_stay_in_their_ranges():
    """Factors are within the stated bounds and vary between members."""
    snow = road.SnowParameters()
    members = ensemble.snow_members(snow, 40, seed=1)
    forces = np.array([m.force_coefficient_n_per_m for m in members])
    assert forces.min() >= 0.5 * snow.force_coefficient_n_per_m
    assert forces.max() <= 2.0 * snow.force_coefficient_n_per_m
    assert len(set(forces)) == 40
    with pytest.raises(ValueError, match="low <= high"):
        ensemble.snow_members(snow, 4, uncertainty={"height_limit_factor": (2.0, 1.0)})


def test_run_ensemble_is_reproducible_and_spread():
    """Same seed, same members; members differ from each other."""
    mix = fleet.fleet_from_config(fleet.DEFAULT_FLEET)
    args = (mix, [80, 120], road.SnowParameters(), road.RoadParameters(length_m=20.0))
    a = ensemble.run_ensemble(*args, members=6, seed=3, max_passages=60)
    b = ensemble.run_ensemble(*args, members=6, seed=3, max_passages=60)
    assert [m.final_height_m for m in a] == [m.final_height_m for m in b]
    assert len({m.final_height_m for m in a}) == 6
    assert a[0].passage_scale == 2.0  # 60 passages would scale 200 by 3.3 > 2
    low, high = ensemble.band([m.final_height_m for m in a])
    assert low < high
