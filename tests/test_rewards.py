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


def test_each_quality_term_sees_only_its_own_fault():
    cfg = R.RewardConfig()
    zeros = np.zeros(4)
    sliding = np.array([0.0, 0.02, 0.0, 0.0])
    turn = np.array([0.0, 0.0, 0.5, 0.0])
    energy = np.array([0.0, 0.0, 0.0, 30.0])
    terms = R.quality_terms(sliding, turn, zeros, energy, cfg)
    assert terms.shape == (4, len(R.QUALITY_TERMS))
    faulty = np.array([[False] * 3, [True, False, False], [False, True, False], [False, False, True]])
    np.testing.assert_allclose(terms[~faulty], 1.0)
    np.testing.assert_allclose(terms[faulty], [np.exp(-2.0), R.r_heading(np.array([0.5]), cfg)[0], np.exp(-1.5)])
    np.testing.assert_allclose(R.r_quality(sliding, turn, zeros, energy, cfg), terms.mean(axis=1))


def test_quality_shares_weigh_the_terms_and_keep_a_perfect_score_at_one():
    shares = (0.35, 0.5, 0.15)
    cfg = R.RewardConfig(quality_shares=shares)
    sliding, turn, energy = np.array([0.0, 0.02, 0.0, 0.0]), np.array([0.0, 0.0, 0.5, 0.0]), np.array([0, 0, 0, 30.0])
    terms = R.quality_terms(sliding, turn, np.zeros(4), energy, cfg)
    quality = R.r_quality(sliding, turn, np.zeros(4), energy, cfg)
    np.testing.assert_allclose(quality[0], 1.0)
    np.testing.assert_allclose(1.0 - quality[1:], np.asarray(shares) * (1.0 - np.diag(terms[1:])))


@pytest.mark.parametrize("shares", [(0.5, 0.5, 0.5), (1.2, -0.1, -0.1), (0.5, 0.5), (np.nan, 0.5, 0.5)])
def test_quality_shares_must_be_three_non_negative_shares_of_one(shares):
    with pytest.raises(ValueError, match="quality_shares"):
        R.RewardConfig(quality_shares=shares)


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


def test_heading_shaping_is_potential_based_and_pays_a_turn_back_when_it_happens():
    cfg = R.RewardConfig(heading_wide_share=0.5, heading_progress_weight=10.0, discount=0.97)
    plain = R.RewardConfig(heading_wide_share=0.5)
    path = np.radians(np.r_[np.linspace(60.0, 0.0, 31), np.zeros(30)])  # turns back from 60 deg in 1 s, then stays
    zeros = np.zeros(len(path) - 1)

    def heading_part(c):
        return 3 * R.r_quality(zeros, path[1:], np.zeros_like(zeros), zeros, c, previous_heading=path[:-1]) - 2

    shaped, level = heading_part(cfg), heading_part(plain)
    # the shaping is k (gamma Phi' - Phi) with Phi = r_heading: its discounted sum telescopes to the endpoints
    gamma = 0.97 ** np.arange(len(zeros))
    extra = np.sum(gamma * (shaped - level))
    phi = R.r_heading(path, plain)
    assert extra == pytest.approx(10.0 * (0.97 ** len(zeros) * phi[-1] - phi[0]), rel=1e-9)
    # the first step of the turn back, against standing still at 60 deg: its gain is paid at once, 1 + k gamma times
    stay = np.radians(np.full(2, 60.0))
    one = np.zeros(1)
    stay_shaped = 3 * R.r_quality(one, stay[1:], one, one, cfg, previous_heading=stay[:1]) - 2
    stay_level = 3 * R.r_quality(one, stay[1:], one, one, plain) - 2
    assert shaped[0] - stay_shaped[0] == pytest.approx((1 + 10.0 * 0.97) * (level[0] - stay_level[0]), rel=1e-9)
    assert level[0] - stay_level[0] > 0
    # without the previous heading, or with k = 0, r_quality is the plain one
    np.testing.assert_allclose(R.r_quality(zeros, path[1:], np.zeros_like(zeros), zeros, cfg),
                               R.r_quality(zeros, path[1:], np.zeros_like(zeros), zeros, plain))


def test_first_step_events_reward_the_preferred_foot_alone_once_per_awaiting_agent():
    from pushstep.learn.rewards import first_step_events

    air = np.array([[3, 0], [1, 3], [3, 3], [2, 1], [0, 3], [3, 0]])
    lead = np.array([1.0, 1.0, -1.0, 1.0, -1.0, -1.0])  # +1 left foot (column 0), -1 right foot (column 1)
    awaiting = np.array([True, True, True, True, True, False])
    np.testing.assert_array_equal(first_step_events(air, 3, lead, awaiting), [1, -1, -1, 0, 1, 0])
    # a foot counts once per flight: on the step its time in the air reaches the minimum, not after
    np.testing.assert_array_equal(first_step_events(air + 1, 3, lead, np.ones(6, bool)), [0, 0, 0, 1, 0, 0])


def test_first_step_leg_names_the_foot_that_stepped_alone():
    from pushstep.learn.rewards import first_step_leg

    air = np.array([[3, 0], [1, 3], [3, 3], [2, 1], [4, 0]])
    awaiting = np.array([True, True, True, True, True])
    np.testing.assert_array_equal(first_step_leg(air, 3, awaiting), [1, -1, 0, 0, 0])
    np.testing.assert_array_equal(first_step_leg(air, 3, np.zeros(5, bool)), [0, 0, 0, 0, 0])


def test_capture_penalty_grows_with_the_capture_point_outside_a_double_stance_and_stops_when_a_foot_lifts():
    cfg = R.RewardConfig(capture_weight=2.0, capture_cap_m=0.5)
    sole = np.array([[-0.12, 0.05, 0.0], [0.12, 0.05, 0.0], [0.12, 0.15, 0.0], [-0.12, 0.15, 0.0]])
    corners = np.broadcast_to(np.stack([sole, sole - [0.0, 0.2, 0.0]]), (4, 2, 4, 3))
    omega0 = np.sqrt(R.GRAVITY / 0.93)
    com = np.tile([0.0, 0.0, 0.93], (4, 1))
    # still over the feet; moving forward so the XCoM is 0.2 m beyond the toes; as fast with the swing foot up;
    # so fast the XCoM is 2 m beyond them (capped)
    velocity = np.array([[0.0, 0.0, 0.0], [0.32 * omega0, 0.0, 0.0], [0.32 * omega0, 0.0, 0.0], [2.12 * omega0, 0, 0]])
    contact = np.array([[True, True], [True, True], [True, False], [True, True]])
    gap = R.stance_capture_gap(com, velocity, corners, contact)
    np.testing.assert_allclose(gap, [0.0, 0.2, 0.0, 2.0], atol=1e-9)
    np.testing.assert_allclose(R.capture_penalty(gap, cfg), [0.0, 2.0 * 0.2, 0.0, 2.0 * 0.5], atol=1e-9)
    assert np.all(R.capture_penalty(gap) == 0.0)  # off by default


def test_gate_imitation_caps_only_the_stances_the_capture_point_has_left():
    r_imit = np.array([0.9, 0.9, -0.95, 0.4, 0.9])
    gap = np.array([0.0, 0.3, 0.3, 0.05, 0.051])
    np.testing.assert_allclose(R.gate_imitation(r_imit, gap, margin_m=0.05, cap=-0.5), [0.9, -0.5, -0.95, 0.4, -0.5])
    np.testing.assert_array_equal(R.gate_imitation(r_imit, gap, margin_m=0.05, cap=1.0), r_imit)  # cap 1 = off


@pytest.mark.parametrize("field, value", [("capture_weight", -1.0), ("capture_cap_m", 0.0),
                                          ("imitation_gate_cap", 1.5), ("imitation_gate_cap", float("nan")),
                                          ("imitation_gate_margin_m", -0.1)])
def test_capture_penalty_constants_are_checked(field, value):
    with pytest.raises(ValueError, match=field):
        R.RewardConfig(**{field: value})
