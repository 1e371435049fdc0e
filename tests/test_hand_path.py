"""The hand's path: lines bit for bit, arcs against their formula, arc length, C² joins, errors."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.spatial.transform import Rotation

from dpct.errors import InvalidScenario
from dpct.model.hand_path import ROTATION_SCALE, HandPath, Pieces
from dpct.model.line import Line

R = np.linspace(0.0, 1.0, 2001)
TILT = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix()


def quaternion(rotvec):
    return Rotation.from_rotvec(rotvec).as_quat().tolist()


def rotation_about(axis, angle):
    return Rotation.from_rotvec(np.multiply.outer(angle, axis)).as_matrix()


def speed2(path, r):
    tangent, angular = path.tangent(r), path.angular(r)
    return np.sum(tangent**2, axis=-1) + ROTATION_SCALE**2 * np.sum(angular**2, axis=-1)


ARC = {"kind": "arc", "center": [0.3, 0.1, 0.25], "axis": [0.0, 0.6, 0.8], "angle": 2.2}
PATHS = {
    "line": ([0.1, 0.2, 0.3], [{"kind": "line", "to": [0.5, -0.1, 0.4]}]),
    "arc": ([0.5, 0.0, 0.2], [ARC]),
    "spline": (
        [0.0, 0.0, 0.0],
        [{"kind": "spline", "points": [[0.1, 0.05, 0.0], [0.2, 0.0, 0.05], [0.35, 0.1, 0.1]]}],
    ),
    "spline with orientations": (
        [0.0, 0.0, 0.0],
        [
            {
                "kind": "spline",
                "points": [[0.1, 0.05, 0.0], [0.2, 0.0, 0.05], [0.35, 0.1, 0.1]],
                "orientations": [
                    quaternion([0.1, 0.0, 0.2]),
                    quaternion([0.3, -0.2, 0.4]),
                    quaternion([0.2, 0.5, 1.0]),
                ],
            }
        ],
    ),
    "pure turn": (
        [0.2, 0.2, 0.2],
        [
            {
                "kind": "spline",
                "points": [[0.2, 0.2, 0.2]] * 3,
                "orientations": [quaternion([0, 0, a]) for a in (0.4, 0.9, 1.5)],
            }
        ],
    ),
    "blended": (
        [0.5, 0.0, 0.2],
        [
            {"kind": "line", "to": [0.5, 0.3, 0.2]},
            {
                "kind": "arc",
                "center": [0.3, 0.3, 0.2],
                "axis": [0.0, 0.0, 1.0],
                "angle": 1.5708,
                "blend": 0.02,
            },
            {
                "kind": "spline",
                "points": [[0.2, 0.6, 0.25], [0.0, 0.6, 0.3], [-0.1, 0.5, 0.3]],
                "orientations": [
                    quaternion([0.0, 0.0, 1.8]),
                    quaternion([0.2, 0.1, 1.9]),
                    quaternion([0.1, 0.0, 2.2]),
                ],
                "blend": 0.03,
            },
            {"kind": "line", "to": [-0.1, 0.2, 0.3], "blend": 0.04},
        ],
    ),
}


@pytest.fixture(scope="module", params=list(PATHS))
def path(request):
    start, segments = PATHS[request.param]
    return HandPath.from_segments(start, TILT, segments)


# --- the line ---------------------------------------------------------------------------------


def test_a_line_is_one_piece_and_plans_bit_for_bit_like_line():
    start, end = np.array([-0.8, 1.732, 0.1]), np.array([-0.5, 1.7, 0.3])
    path, line = HandPath.line(start, end, TILT), Line(start, end, TILT)
    r = np.random.default_rng(1).uniform(0.0, 1.0, 1000)
    assert np.array_equal(path.point(r), line.point(r))
    assert np.array_equal(path.point(0.37), line.point(0.37))
    pieces = path.pieces
    assert pieces.knots.tolist() == [0.0, 1.0] and not pieces.turns
    assert np.array_equal(pieces.position[0, 0], start)
    assert np.array_equal(pieces.position[0, 1], end - start)
    assert np.all(pieces.position[0, 2:] == 0.0) and np.all(pieces.rotation == 0.0)
    assert np.array_equal(pieces.base[0], TILT)
    assert path.length == line.length and path.is_line
    assert np.array_equal(path.rotation_at(r), np.broadcast_to(TILT, (1000, 3, 3)))
    assert np.array_equal(path.tangent(r), np.broadcast_to(end - start, (1000, 3)))
    assert np.all(path.curvature(r) == 0.0) and np.all(path.angular(r) == 0.0)


def test_a_line_segment_is_a_line():
    path = HandPath.from_segments([0.1, 0.2, 0.3], np.eye(3), PATHS["line"][1])
    assert path.is_line
    expected = np.array([0.1, 0.2, 0.3]) + R[:, None] * np.array([0.4, -0.3, 0.1])
    assert np.max(np.abs(path.point(R) - expected)) < 1e-15
    assert path.length == pytest.approx(math.sqrt(0.26), rel=1e-15)


def test_the_pieces_are_read_only_and_checked():
    path = HandPath.line([0, 0, 0], [1, 0, 0], np.eye(3))
    for array in (path.pieces.knots, path.pieces.position, path.pieces.base):
        assert not array.flags.writeable and array.flags.c_contiguous
    with pytest.raises(ValueError, match="knots"):
        Pieces(np.array([0.0, 0.5]), np.zeros((1, 6, 3)), np.eye(3)[None], np.zeros((1, 6, 3)), 0)
    with pytest.raises(ValueError, match="position"):
        Pieces(np.array([0.0, 1.0]), np.zeros((1, 5, 3)), np.eye(3)[None], np.zeros((1, 6, 3)), 0)
    with pytest.raises(ValueError, match="coincide"):
        HandPath.line([1, 2, 3], [1, 2, 3], np.eye(3))


def test_evaluation_takes_scalars_and_arrays():
    path = HandPath.from_segments(*PATHS["blended"][:1], TILT, PATHS["blended"][1])
    assert path.point(0.3).shape == (3,) and path.rotation_at(0.3).shape == (3, 3)
    grid = R.reshape(3, 667, 1)
    for method, tail in [
        (path.point, (3,)),
        (path.tangent, (3,)),
        (path.curvature, (3,)),
        (path.rotation_at, (3, 3)),
        (path.angular, (3,)),
        (path.angular_rate, (3,)),
    ]:
        assert method(grid).shape == (3, 667, 1, *tail)
        assert np.allclose(method(grid).reshape(-1, *tail), method(R))
    assert np.array_equal(path.start, [0.5, 0.0, 0.2]) and not path.is_line
    assert np.allclose(path.end, [-0.1, 0.2, 0.3], atol=1e-12)


# --- the arc ----------------------------------------------------------------------------------


def exact_arc(start, center, axis, angle, r):
    """p = c + cos θ v + sin θ (a × v) + (1 - cos θ)(a·v) a, v = p0 - c (Rodrigues)."""
    v = np.subtract(start, center)
    theta = (angle * np.asarray(r))[..., None]
    return (
        center
        + np.cos(theta) * v
        + np.sin(theta) * np.cross(axis, v)
        + (1.0 - np.cos(theta)) * np.dot(axis, v) * np.asarray(axis)
    )


def test_an_arc_follows_its_formula_to_1e_10():
    start = [0.5, 0.0, 0.2]
    path = HandPath.from_segments(start, TILT, [ARC])
    center, axis, angle = np.array(ARC["center"]), np.array(ARC["axis"]), ARC["angle"]
    r = np.linspace(0.0, 1.0, 20001)
    assert (
        np.max(np.linalg.norm(path.point(r) - exact_arc(start, center, axis, angle, r), axis=1))
        < 1e-10
    )
    turned = rotation_about(axis, angle * r) @ TILT
    error = Rotation.from_matrix(np.swapaxes(turned, 1, 2) @ path.rotation_at(r)).magnitude()
    assert np.max(error) < 1e-10
    v = np.subtract(start, center)
    radius = np.linalg.norm(v - np.dot(axis, v) * axis)
    assert path.length == pytest.approx(angle * math.hypot(radius, ROTATION_SCALE), rel=1e-14)
    assert np.allclose(path.angular(r), angle * axis, atol=1e-9)  # world ω_r = angle · a
    assert np.allclose(path.angular_rate(r), 0.0, atol=1e-7)
    assert path.pieces.turns


def test_a_negative_arc_turns_the_other_way():
    arc = dict(ARC, angle=-1.0)
    path = HandPath.from_segments([0.5, 0.0, 0.2], np.eye(3), [arc])
    exact = exact_arc([0.5, 0.0, 0.2], ARC["center"], ARC["axis"], -1.0, R)
    assert np.max(np.linalg.norm(path.point(R) - exact, axis=1)) < 1e-10


# --- arc length and smoothness, on every kind --------------------------------------------------


def test_r_is_normalised_weighted_arc_length(path):
    r = np.linspace(0.0, 1.0, 50001)
    assert np.max(np.abs(speed2(path, r) / path.length**2 - 1.0)) < 1e-9


def test_p_r_and_their_derivatives_are_continuous_at_every_knot(path):
    knots = path.pieces.knots[1:-1]
    if knots.size == 0:
        return
    e = 1e-12  # the limit from the left, f(k) - e f'(k), by Richardson's extrapolation
    for method in (
        path.point,
        path.tangent,
        path.curvature,
        path.rotation_at,
        path.angular,
        path.angular_rate,
    ):
        left = 2.0 * method(knots - e) - method(knots - 2.0 * e)
        assert np.max(np.abs(left - method(knots))) < 1e-9, method.__name__


def test_the_derivatives_are_those_of_the_position_and_rotation(path):
    r, d = np.linspace(0.01, 0.99, 97), 1e-5
    assert np.allclose(
        (path.point(r + d) - path.point(r - d)) / (2 * d), path.tangent(r), atol=1e-6
    )
    assert np.allclose(
        (path.tangent(r + d) - path.tangent(r - d)) / (2 * d), path.curvature(r), atol=1e-4
    )
    turn = path.rotation_at(r + d) @ np.swapaxes(path.rotation_at(r - d), 1, 2)
    assert np.allclose(Rotation.from_matrix(turn).as_rotvec() / (2 * d), path.angular(r), atol=1e-6)
    assert np.allclose(
        (path.angular(r + d) - path.angular(r - d)) / (2 * d), path.angular_rate(r), atol=1e-4
    )


def test_arc_length_by_quadrature_is_the_length():
    segments = [
        {"kind": "line", "to": [0.3, 0.0, 0.0]},
        {"kind": "spline", "points": [[0.4, 0.1, 0.0], [0.45, 0.2, 0.1]], "blend": 0.05},
        {"kind": "line", "to": [0.2, 0.4, 0.3], "blend": 0.04},
    ]
    path = HandPath.from_segments([0.0, 0.0, 0.0], TILT, segments)
    assert not path.pieces.turns
    knots = path.pieces.knots

    def speed(r):
        return float(np.linalg.norm(path.tangent(r)))

    partial = [quad(speed, a, b, epsabs=1e-15)[0] for a, b in itertools.pairwise(knots)]
    assert sum(partial) == pytest.approx(path.length, rel=1e-10)
    assert np.allclose(np.cumsum(partial), knots[1:] * path.length, rtol=1e-10, atol=0)


def test_a_straight_spline_is_the_line():
    direction = np.array([0.3, -0.4, 1.2]) / 1.3
    spacing = np.array([0.05, 0.12, 0.13, 0.3, 0.31])
    points = np.array([0.1, 0.2, 0.3]) + np.cumsum(spacing)[:, None] * direction
    path = HandPath.from_segments(
        [0.1, 0.2, 0.3], np.eye(3), [{"kind": "spline", "points": points}]
    )
    assert path.length == pytest.approx(spacing.sum(), rel=1e-14)
    line = np.array([0.1, 0.2, 0.3]) + (R * path.length)[:, None] * direction
    assert np.max(np.abs(path.point(R) - line)) < 1e-12
    assert not path.pieces.turns


def test_a_pure_turn_has_the_length_of_its_angle():
    start, segments = PATHS["pure turn"]
    path = HandPath.from_segments(start, np.eye(3), segments)
    assert path.length == pytest.approx(1.5 * ROTATION_SCALE, rel=1e-12)
    assert np.max(np.abs(path.point(R) - start)) == 0.0
    angle = Rotation.from_matrix(path.rotation_at(R)).as_rotvec()
    assert np.allclose(angle, np.outer(1.5 * R, [0, 0, 1]), atol=1e-10)


def test_spline_orientations_are_passed_through_in_order():
    start, segments = PATHS["spline with orientations"]
    path = HandPath.from_segments(start, TILT, segments)
    quaternions = segments[0]["orientations"]
    last = TILT @ Rotation.from_quat(quaternions[-1]).as_matrix()
    assert np.allclose(path.rotation_at(0.0), TILT, atol=1e-14)
    # orientations are world orientations: the last is where the spline ends
    assert np.allclose(
        path.rotation_at(1.0), Rotation.from_quat(quaternions[-1]).as_matrix(), atol=1e-10
    )
    assert not np.allclose(path.rotation_at(1.0), last)
    for point, q in zip(segments[0]["points"], quaternions, strict=True):
        r = path.nearest(point)
        assert np.allclose(path.point(r), point, atol=1e-9)
        assert np.allclose(path.rotation_at(r), Rotation.from_quat(q).as_matrix(), atol=1e-9)


# --- joins -------------------------------------------------------------------------------------


def corner(blend=None):
    second = {"kind": "line", "to": [0.3, 0.2, 0.0]}
    if blend is not None:
        second["blend"] = blend
    return [{"kind": "line", "to": [0.3, 0.0, 0.0]}, second]


def test_a_blended_corner_is_c2_and_keeps_the_lines_outside_the_blend():
    path = HandPath.from_segments([0.0, 0.0, 0.0], np.eye(3), corner(0.04))
    # the lines, less 0.02 m each side of the corner, stay where they were
    on_first = np.linspace(0.0, 0.28, 50) / path.length
    assert np.allclose(
        path.point(on_first), np.outer(on_first * path.length, [1, 0, 0]), atol=1e-12
    )
    tail = np.linspace(0.02, 0.2, 50)
    r_tail = 1.0 - (0.2 - tail) / path.length
    expected = np.array([0.3, 0.0, 0.0]) + np.outer(tail, [0, 1, 0])
    assert np.allclose(path.point(r_tail), expected, atol=1e-12)
    assert 0.5 - 0.04 + 0.02 * math.sqrt(2.0) < path.length < 0.5  # longer than the chord
    # one-sided second differences agree on both sides of the blend's ends
    d, joins = 1e-4, (0.28 / path.length, r_tail[0])
    bend = np.linalg.norm(path.curvature(0.5 * sum(joins)))
    assert bend > 1.0  # the blend does bend, by about 1/(0.02 m) at its middle
    for join in joins:  # one-sided second differences, of second order
        p = path.point(join + d * np.arange(-3.0, 4.0)[:, None])
        left = (2 * p[3] - 5 * p[2] + 4 * p[1] - p[0]) / d**2
        right = (2 * p[3] - 5 * p[4] + 4 * p[5] - p[6]) / d**2
        assert np.allclose(left, right, atol=1e-2 * bend)
        assert np.allclose(path.curvature(join), 0.0, atol=1e-9)


def hairpin(degrees):
    turn = math.radians(degrees)
    back = [0.3 + 0.2 * math.cos(turn), 0.2 * math.sin(turn), 0.0]
    return [{"kind": "line", "to": [0.3, 0.0, 0.0]}, {"kind": "line", "to": back, "blend": 0.05}]


def test_a_hairpin_blends_and_a_reversal_is_refused():
    path = HandPath.from_segments([0.0, 0.0, 0.0], np.eye(3), hairpin(179.0))
    r = np.linspace(0.0, 1.0, 20001)
    assert np.max(np.abs(speed2(path, r) / path.length**2 - 1.0)) < 1e-9
    with pytest.raises(InvalidScenario, match="doubles back") as raised:
        HandPath.from_segments([0.0, 0.0, 0.0], np.eye(3), hairpin(180.0))
    assert raised.value.key == "hand.path[1].blend"


def test_a_corner_without_a_blend_is_refused_and_names_its_angle():
    with pytest.raises(InvalidScenario, match=r"corner of 90°") as raised:
        HandPath.from_segments([0.0, 0.0, 0.0], np.eye(3), corner())
    assert raised.value.key == "hand.path[1].blend"
    assert "blend" in raised.value.fix


def test_a_tangent_line_to_arc_join_is_a_curvature_jump():
    segments = [
        {"kind": "line", "to": [0.5, 0.3, 0.2]},
        {"kind": "arc", "center": [0.3, 0.3, 0.2], "axis": [0.0, 0.0, 1.0], "angle": 1.0},
    ]
    with pytest.raises(InvalidScenario, match="not C²") as raised:
        HandPath.from_segments([0.5, 0.0, 0.2], np.eye(3), segments)
    assert raised.value.key == "hand.path[1].blend"


def test_c2_joins_need_no_blend():
    straight = [{"kind": "line", "to": [0.3, 0.0, 0.0]}, {"kind": "line", "to": [0.5, 0.0, 0.0]}]
    path = HandPath.from_segments([0.0, 0.0, 0.0], np.eye(3), straight)
    assert np.allclose(path.point(R), np.outer(0.5 * R, [1, 0, 0]), atol=1e-15)
    halves = [dict(ARC, angle=1.1), dict(ARC, angle=1.1)]
    whole = HandPath.from_segments([0.5, 0.0, 0.2], TILT, [ARC])
    joined = HandPath.from_segments([0.5, 0.0, 0.2], TILT, halves)
    assert np.max(np.abs(joined.point(R) - whole.point(R))) < 1e-10
    assert np.max(np.abs(joined.rotation_at(R) - whole.rotation_at(R))) < 1e-10


def test_a_blend_longer_than_half_a_segment_is_refused():
    with pytest.raises(InvalidScenario, match="longer than half") as raised:
        HandPath.from_segments([0.0, 0.0, 0.0], np.eye(3), corner(0.11))
    assert raised.value.key == "hand.path[1].blend"


# --- nearest -----------------------------------------------------------------------------------


def test_nearest_projects_back_onto_an_arc():
    start = [0.5, 0.0, 0.2]
    path = HandPath.from_segments(start, TILT, [ARC])
    center, axis = np.array(ARC["center"]), np.array(ARC["axis"])
    rng = np.random.default_rng(3)
    for r in np.concatenate([rng.uniform(0.0, 1.0, 30), [0.0, 1.0]]):
        on = exact_arc(start, center, axis, ARC["angle"], r)
        axial = center + np.dot(on - center, axis) * axis
        outward = (on - axial) / np.linalg.norm(on - axial)
        off = on + rng.uniform(-0.05, 0.1) * outward + rng.uniform(-0.1, 0.1) * axis
        assert path.nearest(off) == pytest.approx(r, abs=1e-9)


def test_nearest_on_a_line_and_past_its_ends():
    path = HandPath.line([0.0, 0.0, 0.0], [2.0, 0.0, 0.0], np.eye(3))
    assert path.nearest([0.5, 0.3, -0.1]) == pytest.approx(0.25, abs=1e-12)
    assert path.nearest([-1.0, 0.0, 0.0]) == 0.0 and path.nearest([3.0, 1.0, 0.0]) == 1.0


# --- bad input ---------------------------------------------------------------------------------

LINE = {"kind": "line", "to": [0.3, 0.0, 0.0]}
SPLINE = {"kind": "spline", "points": [[0.1, 0.1, 0.0], [0.2, 0.0, 0.0]]}


@pytest.mark.parametrize(
    ("segments", "key", "what"),
    [
        ([], "hand.path", "no segments"),
        ({"kind": "line"}, "hand.path", "list"),
        (["line"], "hand.path[0]", "table"),
        ([{"to": [1, 0, 0]}], "hand.path[0].kind", "no kind"),
        ([{"kind": "circle"}], "hand.path[0].kind", "unknown kind"),
        ([dict(LINE, radius=1.0)], "hand.path[0].radius", "unknown key"),
        ([{"kind": "line"}], "hand.path[0].to", "missing"),
        ([{"kind": "line", "to": [0.0, 0.0, 0.0]}], "hand.path[0].to", "zero length"),
        ([{"kind": "line", "to": [0.0, 0.0]}], "hand.path[0].to", "shape"),
        ([{"kind": "line", "to": [0.0, math.nan, 0.0]}], "hand.path[0].to", "not finite"),
        ([{"kind": "line", "to": ["a", 0.0, 0.0]}], "hand.path[0].to", "numbers"),
        ([dict(LINE, blend=0.01)], "hand.path[0].blend", "first segment"),
        ([LINE, dict(LINE, to=[0.6, 0.0, 0.0], blend=-1.0)], "hand.path[1].blend", "positive"),
        ([dict(ARC, axis=[0.0, 0.0, 2.0])], "hand.path[0].axis", "not 1"),
        ([dict(ARC, angle=0.0)], "hand.path[0].angle", "zero angle"),
        ([dict(ARC, angle=math.inf)], "hand.path[0].angle", "number"),
        ([dict(ARC, angle="1")], "hand.path[0].angle", "number"),
        ([dict(ARC, center=[0.0, 0.0, 5.0], axis=[0.0, 0.0, 1.0])], "hand.path[0].center", "axis"),
        ([dict(ARC, center=[0.0, 0.0, math.inf])], "hand.path[0].center", "not finite"),
        ([dict(SPLINE, points=[[0.1, 0.1, 0.0]])], "hand.path[0].points", "2 or more"),
        ([dict(SPLINE, points=[0.1, 0.1, 0.0])], "hand.path[0].points", "shape"),
        (
            [dict(SPLINE, points=[[0.1, 0.1, 0.0], [0.1, 0.1, 0.0]])],
            "hand.path[0].points[1]",
            "repeats",
        ),
        ([dict(SPLINE, orientations=[[0, 0, 0, 1]])], "hand.path[0].orientations", "2 points"),
        (
            [dict(SPLINE, orientations=[[0, 0, 0, 1], [0, 0, 0, 2]])],
            "hand.path[0].orientations[1]",
            "norm",
        ),
        (
            [dict(SPLINE, orientations=[[0, 0, 0, 1], [1, 0, 0, 0]])],
            "hand.path[0].orientations[1]",
            "180°",
        ),
    ],
)
def test_bad_segments_are_refused_by_key(segments, key, what):
    with pytest.raises(InvalidScenario, match=what) as raised:
        HandPath.from_segments([0.0, 0.0, 0.0], np.eye(3), segments)
    assert raised.value.key == key
    assert key in str(raised.value) and raised.value.fix


def test_a_bad_start_or_orientation_names_the_hand_keys():
    with pytest.raises(InvalidScenario) as raised:
        HandPath.from_segments([0.0, math.nan, 0.0], np.eye(3), [LINE])
    assert raised.value.key == "hand.start"
    with pytest.raises(InvalidScenario) as raised:
        HandPath.from_segments([0.0, 0.0, 0.0], 2 * np.eye(3), [LINE])
    assert raised.value.key == "hand.orientation"
