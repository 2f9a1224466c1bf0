import itertools

import numpy as np
import pytest

from groundstation.assignment import assign_slots, hungarian


@pytest.mark.parametrize("n", [1, 2, 3, 5, 7])
def test_hungarian_matches_brute_force(n):
    rng = np.random.default_rng(n)
    for _ in range(20):
        c = rng.uniform(0, 100, (n, n))
        best = min(itertools.permutations(range(n)), key=lambda p: sum(c[i, p[i]] for i in range(n)))
        got = hungarian(c.tolist())
        assert sorted(got) == list(range(n))
        assert np.isclose(sum(c[i, got[i]] for i in range(n)), sum(c[i, best[i]] for i in range(n)))


def test_assign_slots_swaps_crossing_vessels():
    assert assign_slots([(0.0, 10.0), (0.0, -10.0)], [(0.0, -5.0), (0.0, 5.0)]) == (1, 0)


def test_assign_slots_refuses_bad_input():
    with pytest.raises(ValueError):
        assign_slots([(0.0, 0.0)], [(0.0, 0.0), (1.0, 1.0)])
    with pytest.raises(ValueError):
        assign_slots([(float("nan"), 0.0)], [(0.0, 0.0)])
    with pytest.raises(ValueError):
        hungarian([[1.0, 2.0]])
