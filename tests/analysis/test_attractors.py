"""What "the same attractor" means (analysis.attractors), on outcomes built by hand."""

import numpy as np

from taichi_gear.analysis.attractors import (
    box_overlap,
    distinct_attractors,
    hausdorff,
    same_attractor,
    same_orbit,
)
from taichi_gear.conventions import KIND_CHAOS, KIND_PERIODIC

#: The two strobe points of a period-2 orbit, and the same orbit a half-turn on.
RING = np.array([[1.0, 0.1], [1.5, -0.2]])


def test_a_periodic_outcome_is_the_same_attractor_where_its_end_lies_on_the_others_orbit():
    assert same_attractor("2-1-0-1-0", "2-1-0-1-0", True, RING[1] + 1e-9, RING, 1e-8)
    assert not same_attractor("2-1-0-1-0", "2-1-0-1-0", True, RING[1] + 1e-7, RING, 1e-8)
    assert not same_attractor("2-1-0-1-0", "2-2-0-2-0", True, RING[1], RING, 1e-8)
    assert same_attractor("chaos", "chaos", False, np.zeros(2), None, 1e-8)


def test_a_points_outcomes_group_into_attractors_most_reached_first():
    """Outcomes 0 and 2 on one period-2 orbit (in either phase), 1 and 3 chaotic, 4 on
    another period-2 orbit of the same code: three attractors, the largest first."""
    other = RING + 0.3
    strobe = np.stack([RING, np.zeros((2, 2)), RING[::-1], np.ones((2, 2)), other])
    kind = np.array([KIND_PERIODIC, KIND_CHAOS, KIND_PERIODIC, KIND_CHAOS, KIND_PERIODIC])
    code = np.array(["2-1-0-1-0", "chaos", "2-1-0-1-0", "chaos", "2-1-0-1-0"], object)
    labels = distinct_attractors(kind, code, strobe, np.array([2, 1, 2, 1, 2]), 1e-8)
    assert labels[0] == labels[2] and labels[1] == labels[3] and len(set(labels)) == 3
    assert labels[4] == 2  # the attractor reached once comes last


def test_orbits_are_one_when_their_point_sets_match_both_ways_and_boxes_by_their_overlap():
    assert same_orbit(RING, RING[::-1] + 1e-9, 1e-8)
    assert not same_orbit(RING, RING[:1], 1e-8)  # not the same number of points
    assert abs(hausdorff(RING, RING + [0.0, 0.01]) - 0.01) < 1e-15
    assert box_overlap(np.array([0, 2, 0, 2.0]), np.array([1, 3, 0, 2.0])) == 0.5
    assert box_overlap(np.array([0, 1, 0, 1.0]), np.array([2, 3, 0, 1.0])) == 0.0
