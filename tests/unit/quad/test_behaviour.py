import numpy as np
import pytest

from ddpi_mav.errors import ConfigError
from ddpi_mav.quad import behaviour as bh
from ddpi_mav.quad import reference as ref


def fly_double_integrator(pd, reference, steps=3000, dt=0.005):
    """True plant pdd = u_p (what the cascade realises exactly); position errors per step."""
    p, v = reference(0.0).p_ned_m - [0.0, 2.0, 0.0], np.zeros(3)
    errors = []
    for k in range(steps):
        r = reference(k * dt)
        u = pd(np.stack([p, v], axis=-1).reshape(-1), r.x_d(), r.a_ned_m_s2)
        v = v + u * dt
        p = p + v * dt
        errors.append(np.linalg.norm(p - reference((k + 1) * dt).p_ned_m))
    return np.array(errors)


def test_position_pd_with_feedforward_converges_onto_the_spiral():
    errors = fly_double_integrator(bh.PositionPD(4.0, 4.0, feedforward=True), ref.Spiral())
    assert errors[0] > 1.0 and errors[-1000:].max() < 0.01


def test_position_pd_without_feedforward_lags_by_the_analytic_amount():
    """Error/reference = s^2 / (s^2 + kd s + kp) at s = j w: |e| = r w^2 / |kp - w^2 + j kd w| horizontally
    (the climb is a ramp: no steady error for this type-2 loop)."""
    kp, kd, r, w = 4.0, 4.0, 2.0, 0.5
    errors = fly_double_integrator(bh.PositionPD(kp, kd), ref.Spiral(radius_m=r, rate_rad_s=w))
    expected = r * w**2 / abs(kp - w**2 + 1j * kd * w)
    np.testing.assert_allclose(errors[-1000:], expected, rtol=0.02)


def test_attitude_pd_wraps_yaw_error():
    pd = bh.AttitudePD(kp=(1.0, 1.0, 1.0), kd=(0.0, 0.0, 0.0))
    x = np.array([0, 0, 0, 0, np.pi - 0.1, 0.0])
    x_d = np.array([0, 0, 0, 0, -np.pi + 0.1, 0.0])
    np.testing.assert_allclose(pd(x, x_d), [0.0, 0.0, 0.2], atol=1e-12)  # the short way round


def test_behaviour_policy_satisfies_the_protocol_and_describes_itself():
    policy = bh.BehaviourPolicy(hover_thrust=0.45)
    assert isinstance(policy, bh.Policy)
    desc = policy.describe()
    assert desc["kind"] == "pd" and desc["hover_thrust"] == 0.45 and desc["position"]["kp_1_s2"] == 4.0
    with pytest.raises(ConfigError, match="hover thrust"):
        bh.BehaviourPolicy(hover_thrust=1.2)


def test_sum_of_sines_is_seeded_in_band_and_has_the_stated_rms():
    a = bh.SumOfSines(amplitude=0.1, count=40, band_rad_s=(1.0, 10.0), seed=7)
    b = bh.SumOfSines(amplitude=0.1, count=40, band_rad_s=(1.0, 10.0), seed=7)
    c = bh.SumOfSines(amplitude=0.1, count=40, band_rad_s=(1.0, 10.0), seed=8)
    np.testing.assert_array_equal(a.omega_rad_s, b.omega_rad_s)
    assert not np.array_equal(a.omega_rad_s, c.omega_rad_s)
    assert a.omega_rad_s.shape == (3, 40) and a.omega_rad_s.min() >= 1.0 and a.omega_rad_s.max() <= 10.0
    t = np.arange(0.0, 600.0, 0.01)
    x = a(t)
    assert x.shape == (t.size, 3)
    np.testing.assert_allclose(a(0.0), 0.0)
    np.testing.assert_allclose(np.sqrt(np.mean(x**2, axis=0)), a.rms(), rtol=0.1)
    # against an explicit double loop
    w = a.omega_rad_s
    explicit = [sum(0.1 * np.sin(w[i, m] * 1.234) for m in range(40)) for i in range(3)]
    np.testing.assert_allclose(a(1.234), explicit, rtol=1e-12)


def test_sum_of_sines_derivative_matches_finite_difference():
    s = bh.SumOfSines(amplitude=0.3, count=5, band_rad_s=(0.5, 3.0), seed=1)
    t, h = np.linspace(0, 5, 50), 1e-6
    np.testing.assert_allclose((s(t + h) - s(t - h)) / (2 * h), s.derivative(t), atol=1e-5)


def test_make_exploration_uses_independent_seeds_and_can_be_off():
    e = bh.make_exploration(0.2, 0.01, 10, (0.5, 5.0), seed=3)
    assert e.position.amplitude == 0.2 and e.attitude.amplitude == 0.01
    assert not np.array_equal(e.position.omega_rad_s, e.attitude.omega_rad_s)
    off = bh.make_exploration(0.0, 0.0, 10, (0.5, 5.0), seed=3)
    assert off.position is None and off.attitude is None
    np.testing.assert_array_equal(off.position_at(1.0), np.zeros(3))
    assert off.describe() == {"position": None, "attitude": None}
    with pytest.raises(ConfigError, match="band"):
        bh.SumOfSines(0.1, 3, band_rad_s=(5.0, 1.0))


def pd_equivalent_laws(kp=4.0, kd=4.0, w=0.5, att_kp=(1.5, 1.5, 2.5), att_kd=(0.2, 0.2, 0.8), hover=0.5):
    """Linear laws on X = [x - x_d, x_d] equal to the PD (with the spiral's feed-forward a_d = -w^2 p_d)."""
    from ddpi_mav.learn import PolynomialBasis
    from ddpi_mav.learn.laws import ControlLaw, ControlLaws

    actor, critic = PolynomialBasis(12, (1,)), PolynomialBasis(12, (2,))
    w_pos, w_att = np.zeros((12, 3)), np.zeros((12, 3))
    for i in range(3):
        w_pos[2 * i, i], w_pos[2 * i + 1, i] = -kp, -kd
        w_att[2 * i, i], w_att[2 * i + 1, i] = -att_kp[i], -att_kd[i]
    for i in range(2):  # horizontal feed-forward of a spiral/circle centred on the origin
        w_pos[6 + 2 * i, i] = -w**2

    def law(loop, weights, hover_thrust):
        return ControlLaw(loop=loop, state_names=tuple(f"x{k}" for k in range(12)), state_units=("-",) * 12,
                          input_names=("u0", "u1", "u2"), input_units=("-",) * 3,
                          actor_exponents=actor.exponents.copy(), actor_weights=weights,
                          critic_exponents=critic.exponents.copy(), critic_weights=np.zeros(critic.n_features),
                          Q_e=100 * np.eye(6), R=np.eye(3), discount=0.01, hover_thrust=hover_thrust)

    return ControlLaws(position=law("position", w_pos, hover), attitude=law("attitude", w_att, None))


def test_learned_policy_with_pd_equivalent_laws_equals_the_pd():
    laws = pd_equivalent_laws(hover=0.47)
    learned = bh.LearnedPolicy(laws)
    pd = bh.BehaviourPolicy(bh.PositionPD(feedforward=True), hover_thrust=0.47)
    assert isinstance(learned, bh.Policy) and learned.hover_thrust == 0.47
    rng = np.random.default_rng(4)
    spiral = ref.Spiral(origin_ned_m=(0.0, 0.0, -3.0))
    for t in rng.uniform(0, 30, size=20):
        r = spiral(t)
        x_p = r.x_d() + rng.normal(scale=0.3, size=6)
        np.testing.assert_allclose(learned.position_input(x_p, r.x_d(), r.a_ned_m_s2),
                                   pd.position_input(x_p, r.x_d(), r.a_ned_m_s2), atol=1e-12)
        x_ad = rng.normal(scale=0.2, size=6)
        x_a = x_ad + rng.normal(scale=0.05, size=6)
        np.testing.assert_allclose(learned.attitude_input(x_a, x_ad), pd.attitude_input(x_a, x_ad), atol=1e-12)
    assert learned.describe()["kind"] == "learned"


def test_learned_policy_falls_back_to_the_pd_for_a_missing_loop():
    from ddpi_mav.learn.laws import ControlLaws

    laws = pd_equivalent_laws(kp=9.0)
    only_position = ControlLaws(position=laws.position, attitude=None)
    fallback = bh.BehaviourPolicy(attitude=bh.AttitudePD(kp=(3.0, 3.0, 3.0)))
    learned = bh.LearnedPolicy(only_position, fallback=fallback)
    x_a, x_ad = np.full(6, 0.1), np.zeros(6)
    np.testing.assert_allclose(learned.attitude_input(x_a, x_ad), fallback.attitude_input(x_a, x_ad))
    assert learned.describe()["attitude"] is None
