import numpy as np
import pinocchio as pin
import pytest

from dpct.model.hand_path import HandPath
from dpct.model.joint_path import build_joint_path
from dpct.model.line import Line
from dpct.model.path_dynamics import build_path_dynamics

from conftest import PAPER_END, PAPER_Q0, PAPER_START, two_link_mass_matrix

UR5_ROTATION = np.array([[0, -1, 0], [-1, 0, 0], [0, 0, -1.0]])


@pytest.fixture(scope="module")
def paths(planar2, ur5):
    planar = build_joint_path(
        planar2, Line(PAPER_START, PAPER_END, np.eye(3)), np.linspace(0, 1, 51), PAPER_Q0
    )
    ur = build_joint_path(
        ur5,
        Line([0.5, -0.2, 0.3], [0.5, 0.2, 0.3], UR5_ROTATION),
        np.linspace(0, 1, 41),
        [-0.585, -1.425, 1.756, -1.902, -1.571, -0.585],
    )
    return {"planar2": planar, "ur5": ur}


@pytest.mark.parametrize("name", ["planar2", "ur5"])
def test_path_dynamics_equals_rnea(paths, name):
    path = paths[name]
    dynamics = build_path_dynamics(path)
    model = path.robot.model
    data = model.createData()
    rng = np.random.default_rng(4)
    for _ in range(5):
        rd, rdd = rng.uniform(-2, 2, size=(2, len(path.r)))
        torque = dynamics.torque(rd, rdd)
        for k in range(len(path.r)):
            q, f1, f2 = path.q[k], path.dq[k], path.ddq[k]
            expected = pin.rnea(model, data, q, f1 * rd[k], f1 * rdd[k] + f2 * rd[k] ** 2)
            scale = max(np.abs(expected).max(), 1e-12)
            np.testing.assert_allclose(torque[k], expected, rtol=0, atol=1e-8 * scale)


def test_ur5_feels_gravity(paths):
    dynamics = build_path_dynamics(paths["ur5"])
    assert np.abs(dynamics.c[:, 1]).min() > 1.0  # the shoulder holds the arm up [N m]


@pytest.mark.parametrize("name", ["planar2", "ur5"])
def test_scalar_state_equation_recovers_the_path_acceleration(paths, name):
    """(16b): x2' = (b x2² + c) / a + Σ d_i u_i, with u from the full equation (14)."""
    dynamics = build_path_dynamics(paths[name])
    rng = np.random.default_rng(5)
    rd, rdd = rng.uniform(-1, 1, size=(2, len(dynamics.r)))
    torque = dynamics.torque(rd, rdd)
    a, b, c, d = dynamics.scalar(rd)
    recovered = (b * rd**2 + c) / a + np.einsum("ki,ki->k", d, torque)
    np.testing.assert_allclose(recovered, rdd, atol=1e-9)


@pytest.mark.parametrize("name", ["planar2", "ur5"])
def test_coefficients_match_crba_and_rnea_term_by_term(paths, name):
    """a = M f' with M from CRBA, b = M f'' + C(q, f') f', c = g(q), each on its own."""
    path = paths[name]
    dynamics = build_path_dynamics(path)
    model = path.robot.model
    data = model.createData()
    for k in range(len(path.r)):
        q, f1, f2 = path.q[k], path.dq[k], path.ddq[k]
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        gravity = pin.computeGeneralizedGravity(model, data, q)
        coriolis = pin.computeCoriolisMatrix(model, data, q, f1) @ f1
        scale = max(np.abs(dynamics.c).max(), 1.0)
        np.testing.assert_allclose(dynamics.a[k], mass @ f1, atol=1e-10 * scale)
        np.testing.assert_allclose(dynamics.b[k], mass @ f2 + coriolis, atol=1e-10 * scale)
        np.testing.assert_allclose(dynamics.c[k], gravity, atol=1e-12 * scale)
        np.testing.assert_allclose(dynamics.mass_matrix[k], mass, atol=1e-14)


@pytest.mark.parametrize("angle", [-0.3, 0.25])
def test_planar2_on_a_circle_about_its_base_has_the_closed_form_dynamics(planar2, angle):
    """The hand on a circle centred on joint 1 keeps the elbow q2 fixed (|p| fixes it), and
    q1 turns with the arc, linear in r: f' = (angle, 0), f'' = 0. Then a = M(q2) f',
    b = (0, m2 l1 lc2 sin q2 angle²) (the only velocity term with q̇2 = 0) and c = 0 (gravity
    is along z), all constant along the path; M is the closed form of the point masses."""
    arc = HandPath.from_segments(
        PAPER_START,
        np.eye(3),
        [{"kind": "arc", "center": [0.0, 0, 0], "axis": [0, 0, 1.0], "angle": angle}],
    )
    path = build_joint_path(planar2, arc, np.linspace(0.0, 1.0, 81), PAPER_Q0)
    np.testing.assert_allclose(path.q[:, 1], PAPER_Q0[1], atol=1e-3)  # the seed's elbow
    np.testing.assert_allclose(path.q[:, 1], path.q[0, 1], rtol=0, atol=1e-11)
    np.testing.assert_allclose(path.q[:, 0], path.q[0, 0] + angle * path.r, rtol=0, atol=1e-11)
    np.testing.assert_allclose(path.dq, np.tile([angle, 0.0], (len(path.r), 1)), atol=1e-10)
    np.testing.assert_allclose(path.ddq, 0.0, atol=1e-8)  # the stencil's noise at 1 mm
    dynamics = build_path_dynamics(path)
    q2 = path.q[0, 1]
    a = two_link_mass_matrix(path.q[0]) @ np.array([angle, 0.0])
    b = np.array([0.0, 0.5 * np.sin(q2) * angle**2])  # m2 l1 lc2 = 1 * 1 * 0.5
    np.testing.assert_allclose(dynamics.a, np.tile(a, (len(path.r), 1)), rtol=0, atol=1e-10)
    np.testing.assert_allclose(dynamics.b, np.tile(b, (len(path.r), 1)), rtol=0, atol=1e-8)
    np.testing.assert_allclose(dynamics.c, 0.0, atol=1e-12)
