import numpy as np
import pytest

from dpct.errors import JointLimitCrossed, SingularLine, Unreachable
from dpct.model.joint_path import build_joint_path, fd_weights
from dpct.model.line import Line

from conftest import PAPER_END, PAPER_Q0, PAPER_START, two_link_ik, two_link_jacobian

PAPER_LINE = Line(PAPER_START, PAPER_END, np.eye(3))


def closed_form_derivatives(q: np.ndarray, delta: np.ndarray):
    """f' and f'' of the two-link IK along a straight line, from the closed-form Jacobian.

    J f' = Δ; differentiating J(q(r)) f'(r) = Δ gives J f'' = -(dJ/dr) f'.
    """
    jac = two_link_jacobian(q)
    f1 = np.linalg.solve(jac, delta)
    w1, w12 = f1[0], f1[0] + f1[1]
    s1, c1 = np.sin(q[0]), np.cos(q[0])
    s12, c12 = np.sin(q[0] + q[1]), np.cos(q[0] + q[1])
    djac = np.array([[-c1 * w1 - c12 * w12, -c12 * w12], [-s1 * w1 - s12 * w12, -s12 * w12]])
    f2 = np.linalg.solve(jac, -djac @ f1)
    return f1, f2


@pytest.fixture(scope="module")
def paper_path(planar2):
    return build_joint_path(planar2, PAPER_LINE, np.linspace(0, 1, 101), PAPER_Q0)


def test_fd_weights_are_the_classic_five_point_stencils():
    first = fd_weights((-2, -1, 1, 2), 1)
    np.testing.assert_allclose(first, [0, 1 / 12, -2 / 3, 2 / 3, -1 / 12], atol=1e-15)
    second = fd_weights((-2, -1, 1, 2), 2)
    np.testing.assert_allclose(second, [-5 / 2, -1 / 12, 4 / 3, 4 / 3, -1 / 12], atol=1e-15)
    # One-sided: exact on polynomials of degree 4.
    forward = fd_weights((1, 2, 3, 4), 2)
    x = np.arange(5.0)
    np.testing.assert_allclose(forward @ (x**4 - x**3), 0.0, atol=1e-12)  # f''(0) = 0


def test_joint_path_follows_the_elbow_up_branch(paper_path):
    points = PAPER_LINE.point(paper_path.r)
    np.testing.assert_allclose(paper_path.q, two_link_ik(points), atol=1e-12)
    assert np.all(paper_path.q[:, 1] > 0)


def test_other_seed_follows_the_other_branch(planar2):
    path = build_joint_path(planar2, PAPER_LINE, np.linspace(0, 1, 21), [2.3, -0.609])
    np.testing.assert_allclose(path.q, two_link_ik(PAPER_LINE.point(path.r), -1), atol=1e-12)


def test_derivatives_match_closed_form(paper_path):
    delta = PAPER_LINE.delta[:2]
    f1_err = f2_err = 0.0
    for q, f1, f2 in zip(paper_path.q, paper_path.dq, paper_path.ddq, strict=True):
        exact1, exact2 = closed_form_derivatives(q, delta)
        f1_err = max(f1_err, np.abs(f1 - exact1).max())
        f2_err = max(f2_err, np.abs(f2 - exact2).max())
    # Measured: 7e-11 and 2e-10 at the default 1 mm step (joint_path module docstring).
    assert f1_err < 1e-9
    assert f2_err < 3e-9


def test_evaluate_off_the_grid(paper_path):
    r = np.array([0.0, 0.013, 0.5037, 0.999, 1.0])
    q, f1, f2 = paper_path.evaluate(r)
    np.testing.assert_allclose(q, two_link_ik(PAPER_LINE.point(r)), atol=1e-12)
    for k in range(len(r)):
        exact1, exact2 = closed_form_derivatives(q[k], PAPER_LINE.delta[:2])
        np.testing.assert_allclose(f1[k], exact1, atol=1e-9)
        np.testing.assert_allclose(f2[k], exact2, atol=3e-9)


def test_one_sided_stencil_at_the_workspace_boundary(planar2):
    # The line ends 1.5 mm inside the 2 m reach: the central stencil's outer point past the
    # end is out of reach, so the end uses the one-sided stencil.
    line = Line([1.0, 0.0, 0.0], [1.9985, 0.0, 0.0], np.eye(3))
    path = build_joint_path(planar2, line, np.linspace(0.9, 1, 11), [-0.3, 0.6])
    exact1, _ = closed_form_derivatives(path.q[-1], line.delta[:2])
    # f grows like a square root towards the boundary (condition number 65 here), so even
    # the five-point one-sided stencil is only good to about 1.4% at a 1 mm step.
    np.testing.assert_allclose(path.dq[-1], exact1, rtol=0.02)


def test_unreachable_line_says_where(planar2):
    line = Line([1.5, 0.0, 0.0], [2.5, 0.0, 0.0], np.eye(3))
    with pytest.raises((Unreachable, SingularLine)) as info:
        build_joint_path(planar2, line, np.linspace(0, 1, 21), [0.0, 1.0])
    assert 0 < info.value.r <= 1
    assert "r = " in str(info.value) and "hand at (" in str(info.value)


def test_singular_line_gives_condition_number(planar2):
    line = Line([1.0, 0.0, 0.0], [1.99, 0.0, 0.0], np.eye(3))
    with pytest.raises(SingularLine) as info:
        build_joint_path(planar2, line, np.linspace(0, 1, 21), [-1.0, 2.0], max_condition=20)
    assert 20 < info.value.condition < 25  # closed form: 24.9 at x = 1.99 m
    assert f"{info.value.condition:.3g}" in str(info.value)


def test_joint_limit_crossed_names_the_joint(planar2):
    robot = planar2.with_limits(position=([-np.pi, 0.0], [np.pi, 0.65]))
    with pytest.raises(JointLimitCrossed) as info:
        build_joint_path(robot, PAPER_LINE, np.linspace(0, 1, 51), PAPER_Q0)
    assert info.value.joint == "joint2" and 0 < info.value.r < 1
    assert "position limits" in str(info.value)


def test_ur5_path_stays_on_the_line(ur5):
    rotation = np.array([[0, -1, 0], [-1, 0, 0], [0, 0, -1.0]])
    line = Line([0.5, -0.2, 0.3], [0.5, 0.2, 0.3], rotation)
    seed = [-0.585, -1.425, 1.756, -1.902, -1.571, -0.585]
    path = build_joint_path(ur5, line, np.linspace(0, 1, 41), seed)
    for r, q, f1 in zip(path.r, path.q, path.dq, strict=True):
        placement = ur5.tip_placement(q)
        np.testing.assert_allclose(placement.translation, line.point(r), atol=1e-10)
        np.testing.assert_allclose(placement.rotation, rotation, atol=1e-10)
        # f' maps to the line's direction: J f' = [Δ, 0].
        twist = ur5.tip_jacobian(q) @ f1
        np.testing.assert_allclose(twist, np.r_[line.delta, 0, 0, 0], atol=1e-8)


def test_a_seed_a_turn_away_is_brought_within_the_limits(planar2):
    """IK from [0.3, 0.3] lands on q1 = 1.699 - 2π, outside ±π: the same pose a turn back."""
    path = build_joint_path(planar2, PAPER_LINE, np.linspace(0, 1, 11), [0.3, 0.3])
    np.testing.assert_allclose(path.q, two_link_ik(PAPER_LINE.point(path.r)), atol=1e-12)


def test_interpolant_is_the_quintic_hermite_of_scipy(paper_path):
    from scipy.interpolate import BPoly

    peer = BPoly.from_derivatives(
        paper_path.r, np.stack([paper_path.q, paper_path.dq, paper_path.ddq], axis=1)
    )
    r = np.linspace(0.0, 1.0, 997)
    q, f1, f2 = paper_path.interpolate(r)
    np.testing.assert_allclose(q, peer(r), atol=1e-13)
    np.testing.assert_allclose(f1, peer(r, 1), atol=1e-10)
    np.testing.assert_allclose(f2, peer(r, 2), atol=1e-7)


def test_interpolant_matches_the_closed_form_between_samples(paper_path):
    r = np.linspace(0.0, 1.0, 997)
    q, f1, f2 = paper_path.interpolate(r)
    np.testing.assert_allclose(q, two_link_ik(PAPER_LINE.point(r)), atol=1e-12)
    for k in range(0, len(r), 7):
        exact1, exact2 = closed_form_derivatives(q[k], PAPER_LINE.delta[:2])
        np.testing.assert_allclose(f1[k], exact1, atol=1e-9)
        np.testing.assert_allclose(f2[k], exact2, atol=1e-6)  # FD noise of f'' / spacing
    assert paper_path.interpolation_error.max() < 1e-12


def test_at_uses_exact_ik_where_the_interpolant_is_too_coarse(planar2):
    # Five samples on a line that sweeps the elbow: the interpolant misses by far more than
    # the tolerance, so at() falls back to exact IK and matches the closed form anyway.
    line = Line([1.9, 0.0, 0.0], [0.3, 0.0, 0.0], np.eye(3))
    path = build_joint_path(planar2, line, np.linspace(0, 1, 5), [-0.3, 0.6])
    assert path.interpolation_error.max() > 1e-6
    r = np.linspace(0.0, 1.0, 41)
    q, _, _ = path.at(r)
    np.testing.assert_allclose(q, two_link_ik(line.point(r)), atol=1e-12)
    assert np.abs(path.interpolate(r)[0] - q).max() > 1e-6


def test_a_line_off_the_arms_plane_is_unreachable(planar2):
    # The xy task leaves z free: the planar arm's tip is at z = 0, so a line at z = 0.1 would
    # be tracked in x and y with the hand 10 cm from the part.
    line = Line([-0.8, 1.732, 0.1], [-0.5, 1.732, 0.1], np.eye(3))
    with pytest.raises(Unreachable, match=r"tip is at z = 0 m there, not on the line at z = 0.1"):
        build_joint_path(planar2, line, np.linspace(0, 1, 11), PAPER_Q0)


def test_third_derivative_matches_the_closed_form(paper_path):
    """f‴ against the five-point derivative of the closed-form f″ of the two-link IK."""
    r = np.linspace(0.01, 0.99, 41)
    h = 1e-3
    exact = (
        sum(
            w * np.array([closed_form_derivatives(q, PAPER_LINE.delta[:2])[1] for q in qs])
            for w, qs in zip(
                fd_weights((-2, -1, 1, 2), 1),
                (two_link_ik(PAPER_LINE.point(r + k * h)) for k in (0, -2, -1, 1, 2)),
                strict=True,
            )
        )
        / h
    )
    np.testing.assert_allclose(paper_path.third(r), exact, atol=1e-4 * np.abs(exact).max())


def test_a_start_beyond_the_reach_says_how_far(planar2):
    """The two 1 m links reach 2 m: a start at 2.5 m is out of reach by 500 mm."""
    line = Line([2.5, 0.0, 0.0], [2.6, 0.0, 0.0], np.eye(3))
    with pytest.raises(Unreachable, match="out of reach: 500 mm beyond the 2 m"):
        build_joint_path(planar2, line, np.linspace(0, 1, 5), [0.1, 0.1])


class _Curve:
    """A line presented as a general hand path, so that the Python tracer follows it."""

    turns = False

    def __init__(self, line: Line) -> None:
        self.line = line

    def __getattr__(self, name):
        return getattr(self.line, name)


@pytest.mark.parametrize(("arm", "samples"), [("planar2", 41), ("ur5", 41), ("planar2", 3)])
def test_the_path_tracer_follows_a_line_as_the_kernels_do(arm, samples, request):
    """The continuation and stencil of curved paths (joint_path._PathTracer) give the line
    kernels' joint path on a line: f to round-off, f' to 1e-10 and f'' to 5e-8, the
    stencil's noise at a 1 mm step (its IK solutions, each within 1e-12 of its target,
    may differ by 1e-13 between the two, over h² = 6e-6 on the UR5's line). On 3 samples
    each step is too long to take at once, and both halve it."""
    robot = request.getfixturevalue(arm)
    if arm == "planar2":
        line, seed = PAPER_LINE, PAPER_Q0
    else:
        rotation = np.array([[0, -1, 0], [-1, 0, 0], [0, 0, -1.0]])
        line = Line([0.5, -0.2, 0.3], [0.5, 0.2, 0.3], rotation)
        seed = [-0.585, -1.425, 1.756, -1.902, -1.571, -0.585]
    r = np.linspace(0, 1, samples)
    compiled = build_joint_path(robot, line, r, seed)
    traced = build_joint_path(robot, _Curve(line), r, seed)
    np.testing.assert_allclose(traced.q, compiled.q, rtol=0, atol=1e-13)
    np.testing.assert_allclose(traced.dq, compiled.dq, rtol=0, atol=1e-10)
    np.testing.assert_allclose(traced.ddq, compiled.ddq, rtol=0, atol=5e-8)
    np.testing.assert_allclose(traced.condition, compiled.condition, rtol=1e-9)


def test_ik_follows_a_helix_and_its_turning_orientation(ur5):
    """Along a curved, turning path every sample is exact IK (to 1e-9 in position and
    orientation), and f' maps to the path's twist: J f' = (dp/dr, ω_r), to the stencil's
    truncation where it straddles a spline point (the path is C², its third derivative
    steps there, so the five-point f' errs by about h² Δp‴: 3e-6 there, below 1e-8 elsewhere)."""
    import pinocchio as pin

    from dpct.model.hand_path import HandPath

    from conftest import helix_segments

    rotation = np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]])  # tool z down
    start = np.array([0.5, -0.2, 0.3])
    helix = HandPath.from_segments(start, rotation, list(helix_segments(rotation)))
    seed = [-0.585, -1.425, 1.756, -1.902, -1.571, -0.585]
    path = build_joint_path(ur5, helix, np.linspace(0, 1, 61), seed)
    for r, q, f1 in zip(path.r, path.q, path.dq, strict=True):
        placement = ur5.tip_placement(q)
        np.testing.assert_allclose(placement.translation, helix.point(r), rtol=0, atol=1e-9)
        turn = pin.log3(placement.rotation @ helix.rotation_at(r).T)
        assert np.abs(turn).max() <= 1e-9
        twist = ur5.tip_jacobian(q) @ f1
        np.testing.assert_allclose(twist, np.r_[helix.tangent(r), helix.angular(r)], atol=1e-5)
