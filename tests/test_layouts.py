import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from pushstep.world.layouts import MIN_CENTRE_DISTANCE_M, column, crowd, grid, line, line_abreast, make_layout


def test_line_spacing_and_heading():
    layout = line(5, spacing=0.4, heading=math.pi / 2)
    gaps = np.linalg.norm(np.diff(layout.positions, axis=0), axis=1)
    assert gaps == pytest.approx([0.4] * 4)
    assert np.diff(layout.positions, axis=0)[0] == pytest.approx([0.0, 0.4], abs=1e-12)
    assert np.all(layout.headings == pytest.approx(math.pi / 2))


def test_column_and_line_abreast_geometry():
    c = column(3, spacing=0.6, heading=0.0)
    assert c.positions.mean(axis=0) == pytest.approx([0, 0], abs=1e-12)
    assert np.ptp(c.positions[:, 1]) == pytest.approx(0.0)
    a = line_abreast(3, spacing=0.6, heading=0.0)
    assert np.ptp(a.positions[:, 0]) == pytest.approx(0.0)
    assert np.diff(a.positions[:, 1]) == pytest.approx([0.6, 0.6])


@pytest.mark.parametrize("density", [1.0, 2.5, 4.0])
def test_crowd_density_is_as_requested(density):
    layout = crowd(400, density=density, seed=3)
    # Density in the crowd's interior: people within 2 m of the centre over that disc's area.
    distance = np.linalg.norm(layout.positions - np.median(layout.positions, axis=0), axis=1)
    inside = np.sum(distance < 2.0)
    assert inside / (math.pi * 4.0) == pytest.approx(density, rel=0.2)
    nearest = cKDTree(layout.positions).query(layout.positions, k=2)[0][:, 1]
    assert nearest.min() >= MIN_CENTRE_DISTANCE_M


def test_crowd_is_seeded():
    assert np.array_equal(crowd(30, density=2.0, seed=1).positions, crowd(30, density=2.0, seed=1).positions)
    assert not np.array_equal(crowd(30, density=2.0, seed=1).positions, crowd(30, density=2.0, seed=2).positions)


def test_crowd_by_area():
    layout = crowd(50, area=(5.0, 4.0))
    assert layout.count == 50


@pytest.mark.parametrize("call, field", [
    (lambda: line(3, spacing=-0.5), "spacing"),
    (lambda: line(0, spacing=0.5), "agents"),
    (lambda: crowd(10, density=50.0), "density"),
    (lambda: crowd(10, density=float("nan")), "density"),
    (lambda: make_layout("blob", n=3), "layout"),
    (lambda: grid(-1), "agents"),
])
def test_bad_layouts_raise_value_error_naming_the_field(call, field):
    with pytest.raises(ValueError, match=field):
        call()
