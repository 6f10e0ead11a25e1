import numpy as np
import pytest

from pushstep.learn import rewards as R
from pushstep.physics.measures import GRAVITY


def test_cop_target_reduces_to_com_at_rest_and_follows_eq3():
    com = np.array([[0.1, -0.2, 0.95]])
    zero = np.zeros((1, 3))
    np.testing.assert_allclose(R.cop_target(com, zero, zero, np.array([700.0]), 72.0), com[:, :2])
    p = np.array([[10.0, -5.0, 0.0]])
    L = np.array([[2.0, 3.0, 0.0]])
    fz = np.array([700.0])
    got = R.cop_target(com, p, L, fz, 72.0)
    expected_x = 0.1 + 4 * 10.0 * 0.95 / 700 + 6 * 3.0 / 700
    expected_y = -0.2 + 4 * -5.0 * 0.95 / 700 - 6 * 2.0 / 700
    np.testing.assert_allclose(got, [[expected_x, expected_y]])


def test_cop_target_sign_matches_angular_momentum_dynamics():
    # The x-component of dL/dt = (c - x) x f with f = (0, 0, fz): dL_x/dt = (c_y - x_y) fz, dL_y/dt = -(c_x - x_x) fz.
    # CoP target of Eq. 3 must produce dL/dt = -d_h L for p = 0.
    com = np.array([[0.0, 0.0, 1.0]])
    L = np.array([[1.5, -2.0, 0.0]])
    fz = 720.0
    c = R.cop_target(com, np.zeros((1, 3)), L, np.array([fz]), 72.0)
    ldot = np.cross(np.concatenate([c, [[0.0]]], axis=1) - com, [[0.0, 0.0, fz]])
    np.testing.assert_allclose(ldot[0, :2], -6.0 * L[0, :2])


def test_cop_target_clamps_small_vertical_force():
    com = np.array([[0.0, 0.0, 1.0]])
    p = np.array([[10.0, 0.0, 0.0]])
    got = R.cop_target(com, p, np.zeros((1, 3)), np.array([0.0]), 72.0)
    assert np.isfinite(got).all()
    np.testing.assert_allclose(got[0, 0], 4 * 10.0 / (0.3 * 72.0 * GRAVITY))


def test_balance_reward_forms():
    com = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    goal = np.array([[0.0, 0.0, 1.0], [0.3, 0.4, 1.0]])
    cop = np.zeros((2, 3))
    cop_goal = np.array([[0.0, 0.0], [0.0, 1.0]])
    got = R.r_balance(com, goal, cop, cop_goal, np.array([True, False]))
    np.testing.assert_allclose(got, [2.0, np.exp(-0.5)])


def test_support_centre_uses_feet_in_contact():
    soles = np.array([[[0.0, 0.1], [0.0, -0.1]]] * 3)
    contact = np.array([[True, True], [True, False], [False, False]])
    np.testing.assert_allclose(R.support_centre(soles, contact), [[0, 0], [0, 0.1], [0, 0]])
    np.testing.assert_allclose(R.com_target(np.array([[1.0, 2.0]]), 0.9), [[1.0, 2.0, 0.9]])


def test_quality_terms_and_total():
    cfg = R.RewardConfig()
    perfect = R.r_quality(np.zeros(1), np.array([0.3]), np.array([0.3]), np.zeros(1), cfg)
    np.testing.assert_allclose(perfect, 1.0)
    # wrap-around: headings pi - 0.1 and -pi + 0.1 are 0.2 rad apart
    wrapped = R.r_quality(np.zeros(1), np.array([np.pi - 0.1]), np.array([-np.pi + 0.1]), np.zeros(1), cfg)
    np.testing.assert_allclose(wrapped, (2 + np.exp(-0.2 / cfg.heading_scale_rad)) / 3)
    bad = R.r_quality(np.array([0.05]), np.zeros(1), np.zeros(1), np.array([100.0]), cfg)
    np.testing.assert_allclose(bad, (np.exp(-5) + 1 + np.exp(-5)) / 3)
    energy = R.internal_kinetic_energy(np.array([40.0, 10.0]), 72.0, np.array([[1.0, 0, 0], [1.0, 0, 0]]))
    np.testing.assert_allclose(energy, [4.0, 0.0])
    total = R.total_reward(np.array([1.0, -1.0]), np.array([2.0, 0.0]), np.array([1.0, 0.0]))
    np.testing.assert_allclose(total, [0.6 + 0.4 + 0.2, 0.0])


def test_wide_heading_term_keeps_a_gradient_where_the_narrow_one_is_flat():
    narrow, wide = R.RewardConfig(), R.RewardConfig(heading_wide_share=0.5)
    turns = np.deg2rad([0.0, 90.0, 100.0, 170.0, 180.0])

    def heading_part(cfg):  # r_quality with perfect feet and no effort isolates r_heading
        return 3 * R.r_quality(np.zeros(5), turns, np.zeros(5), np.zeros(5), cfg) - 2

    n, w = heading_part(narrow), heading_part(wide)
    np.testing.assert_allclose([n[0], w[0], w[-1]], [1.0, 1.0, 0.5 * np.exp(-np.pi / 0.35)], atol=1e-12)
    assert n[1] - n[2] < 0.01 < w[1] - w[2]  # 90 -> 100 deg: the narrow term barely moves
    assert w[3] > w[4] and np.all(np.diff(w) < 0)
    np.testing.assert_allclose(w[1], 0.5 * np.exp(-np.pi / 2 / 0.35) + 0.25)


@pytest.mark.parametrize("n", [1, 5])
def test_vectorised_shapes(n):
    rng = np.random.default_rng(0)
    com = rng.normal(size=(n, 3))
    assert R.cop_target(com, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), np.full(n, 700.0), 72.0).shape == (n, 2)
