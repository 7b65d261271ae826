"""cpgm.robot: the inscribed and circumscribed radii, from numbers or a footprint."""

from __future__ import annotations

import dataclasses
import math

import pytest

from cpgm import InvalidInput, Robot


def test_circle_has_equal_radii() -> None:
    robot = Robot.circle(0.2)
    assert robot.inscribed_radius == 0.2
    assert robot.circumscribed_radius == 0.2
    assert Robot.circle(0.0) == Robot(0.0, 0.0)


def test_radii_are_stored_as_floats() -> None:
    robot = Robot(1, 2)
    assert isinstance(robot.inscribed_radius, float)
    assert isinstance(robot.circumscribed_radius, float)
    assert robot == Robot(1.0, 2.0)


def test_robot_is_immutable() -> None:
    robot = Robot(0.1, 0.2)
    with pytest.raises(dataclasses.FrozenInstanceError):
        robot.inscribed_radius = 0.3  # type: ignore[misc]


@pytest.mark.parametrize(
    ("ri", "rw"),
    [(0.3, 0.2), (-0.1, 0.2), (-0.2, -0.1), (math.nan, 0.2), (0.1, math.nan), (0.1, math.inf)],
)
def test_inconsistent_radii_are_rejected(ri: float, rw: float) -> None:
    with pytest.raises(InvalidInput) as error:
        Robot(ri, rw)
    assert set(error.value.details) == {"inscribed_radius", "circumscribed_radius"}


@pytest.mark.parametrize("radius", [-0.5, math.nan, math.inf])
def test_circle_rejects_bad_radius(radius: float) -> None:
    with pytest.raises(InvalidInput):
        Robot.circle(radius)


# --------------------------------------------------------------------- footprints
def test_centred_rectangle() -> None:
    # 0.6 m x 0.4 m: the nearest edges are the long ones, 0.2 m away; the
    # corners are sqrt(0.3^2 + 0.2^2) = sqrt(0.13) m away.
    robot = Robot.from_footprint([(-0.3, -0.2), (0.3, -0.2), (0.3, 0.2), (-0.3, 0.2)])
    assert robot.inscribed_radius == pytest.approx(0.2, rel=1e-12)
    assert robot.circumscribed_radius == pytest.approx(math.sqrt(0.13), rel=1e-12)


def test_rectangle_with_the_origin_off_centre() -> None:
    # x in [-0.1, 0.5], y in [-0.2, 0.3]: edges at 0.1, 0.5, 0.2, 0.3 m; the
    # farthest corner is (0.5, 0.3).
    robot = Robot.from_footprint([[-0.1, -0.2], [0.5, -0.2], [0.5, 0.3], [-0.1, 0.3]])
    assert robot.inscribed_radius == pytest.approx(0.1, rel=1e-12)
    assert robot.circumscribed_radius == pytest.approx(math.sqrt(0.34), rel=1e-12)


def test_triangle() -> None:
    # Legs on x = -1 and y = -1 (1 m away), hypotenuse on x + y = 1, whose
    # distance from the origin is 1 / sqrt(2); the far vertices are sqrt(5) away.
    robot = Robot.from_footprint([(-1.0, -1.0), (2.0, -1.0), (-1.0, 2.0)])
    assert robot.inscribed_radius == pytest.approx(1.0 / math.sqrt(2.0), rel=1e-12)
    assert robot.circumscribed_radius == pytest.approx(math.sqrt(5.0), rel=1e-12)


def test_vertex_order_does_not_matter() -> None:
    points = [(-1.0, -1.0), (2.0, -1.0), (-1.0, 2.0)]
    assert Robot.from_footprint(points[::-1]) == Robot.from_footprint(points)
    assert Robot.from_footprint(points[1:] + points[:1]) == Robot.from_footprint(points)


def test_non_convex_footprint_measures_edges_as_segments() -> None:
    # An L: the rectangle [-1, 2] x [-1, 1] plus the strip [2, 4] x [-1, -0.5].
    # The edge from (4, -0.5) to (2, -0.5) lies on y = -0.5, a line 0.5 m from
    # the origin, but the segment's nearest point is (2, -0.5): Ri stays 1.
    robot = Robot.from_footprint([(-1, -1), (4, -1), (4, -0.5), (2, -0.5), (2, 1), (-1, 1)])
    assert robot.inscribed_radius == pytest.approx(1.0, rel=1e-12)
    assert robot.circumscribed_radius == pytest.approx(math.sqrt(17.0), rel=1e-12)


def test_origin_on_an_edge_gives_zero_inscribed_radius() -> None:
    robot = Robot.from_footprint([(0.0, -1.0), (2.0, -1.0), (2.0, 1.0), (0.0, 1.0)])
    assert robot.inscribed_radius == pytest.approx(0.0, abs=1e-15)
    assert robot.circumscribed_radius == pytest.approx(math.sqrt(5.0), rel=1e-12)


@pytest.mark.parametrize(
    "points",
    [
        [],
        [(0.0, 1.0)],
        [(-1.0, -1.0), (1.0, 1.0)],
        [(1.0, 1.0), (2.0, 1.0), (2.0, 2.0), (1.0, 2.0)],  # origin outside
        [(-1.0, 0.5), (1.0, 0.5), (0.0, 2.0)],  # origin outside, below
        [(-1.0, 0.0), (0.0, 0.0), (1.0, 0.0)],  # no area
        [(-1.0, -1.0), (1.0, math.nan), (0.0, 1.0)],
        [(-1.0, -1.0, 0.0), (1.0, -1.0, 0.0), (0.0, 1.0, 0.0)],
        [[-1.0, -1.0], [1.0], [0.0, 1.0]],
    ],
    ids=[
        "empty",
        "one point",
        "two points",
        "origin outside",
        "origin outside a triangle",
        "zero area",
        "NaN",
        "3-D points",
        "ragged",
    ],
)
def test_bad_footprints_are_rejected(points: list[tuple[float, ...]]) -> None:
    with pytest.raises(InvalidInput):
        Robot.from_footprint(points)
