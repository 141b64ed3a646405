import numpy as np
import pytest

from ddpi_mav.errors import ConfigError
from ddpi_mav.quad import reference as ref

ALL = [
    ref.Spiral(origin_ned_m=(1.0, -2.0, -3.0)),
    ref.Circle(radius_m=1.5, rate_rad_s=0.7),
    ref.FigureEight(radius_m=3.0, rate_rad_s=0.4, climb_m_s=0.2),
    ref.Hover(origin_ned_m=(0.0, 0.0, -2.5)),
    ref.Line(speed_m_s=1.2, heading_rad=0.6, climb_m_s=0.3),
    ref.transition_to((0.0, 0.0, 0.0), ref.Spiral(origin_ned_m=(0.0, 0.0, -2.5)), speed_m_s=1.0),
]


def test_spiral_is_the_seed_spiral_in_ned():
    t = np.linspace(0.0, 20.0, 101)
    point = ref.Spiral()(t)
    seed_z_up = np.stack([2 * np.sin(0.5 * t), 2 * np.cos(0.5 * t), 0.8 * t], axis=-1)
    np.testing.assert_allclose(point.p_ned_m[:, :2], seed_z_up[:, :2], atol=1e-12)
    np.testing.assert_allclose(point.p_ned_m[:, 2], -seed_z_up[:, 2], atol=1e-12)  # climbing: down decreases


@pytest.mark.parametrize("reference", ALL, ids=lambda r: r.name)
def test_derivatives_match_finite_differences(reference):
    t = np.linspace(0.1, 12.0, 400)
    h = 1e-5
    mid, plus, minus = reference(t), reference(t + h), reference(t - h)
    np.testing.assert_allclose((plus.p_ned_m - minus.p_ned_m) / (2 * h), mid.v_ned_m_s, atol=1e-5)
    np.testing.assert_allclose((plus.v_ned_m_s - minus.v_ned_m_s) / (2 * h), mid.a_ned_m_s2, atol=1e-5)
    np.testing.assert_allclose((plus.a_ned_m_s2 - minus.a_ned_m_s2) / (2 * h), mid.j_ned_m_s3, atol=1e-4)


@pytest.mark.parametrize("reference", ALL, ids=lambda r: r.name)
def test_vectorised_shapes_and_scalar(reference):
    grid = reference(np.zeros((4, 5)))
    assert grid.p_ned_m.shape == (4, 5, 3) and grid.x_d().shape == (4, 5, 6) and grid.yaw_rad.shape == (4, 5)
    single = reference(2.0)
    assert single.p_ned_m.shape == (3,)
    np.testing.assert_allclose(reference(np.array([2.0])).p_ned_m[0], single.p_ned_m)


def test_x_d_ordering_is_position_velocity_per_axis():
    point = ref.Spiral()(1.3)
    x_d = point.x_d()
    np.testing.assert_allclose(x_d[0::2], point.p_ned_m)
    np.testing.assert_allclose(x_d[1::2], point.v_ned_m_s)


def test_anchored_at_moves_the_start_only():
    base = ref.FigureEight(radius_m=2.0, climb_m_s=0.5)
    moved = base.anchored_at((5.0, 6.0, -7.0))
    np.testing.assert_allclose(moved(0.0).p_ned_m, [5.0, 6.0, -7.0])
    t = np.linspace(0, 9, 30)
    np.testing.assert_allclose(moved(t).p_ned_m - base(t).p_ned_m, np.tile([5.0, 6.0, -7.0], (30, 1)), atol=1e-12)


def test_transition_joins_rest_to_the_target_smoothly():
    target = ref.Spiral(origin_ned_m=(0.0, 0.0, -2.5))
    tr = ref.transition_to((0.0, 0.0, 0.0), target, speed_m_s=1.0)
    start, end, goal = tr(0.0), tr(tr.duration_s), target(0.0)
    np.testing.assert_allclose(start.p_ned_m, 0.0, atol=1e-12)
    np.testing.assert_allclose(start.v_ned_m_s, 0.0, atol=1e-12)
    np.testing.assert_allclose(start.a_ned_m_s2, 0.0, atol=1e-12)
    np.testing.assert_allclose(end.p_ned_m, goal.p_ned_m, atol=1e-9)
    np.testing.assert_allclose(end.v_ned_m_s, goal.v_ned_m_s, atol=1e-9)
    np.testing.assert_allclose(end.a_ned_m_s2, goal.a_ned_m_s2, atol=1e-9)
    distance = np.linalg.norm(goal.p_ned_m)
    assert tr.duration_s == pytest.approx(max(2.0, 1.875 * distance))
    # after the end it extrapolates the target's end state (constant acceleration)
    late = tr(tr.duration_s + 0.01)
    np.testing.assert_allclose(late.v_ned_m_s, goal.v_ned_m_s + 0.01 * goal.a_ned_m_s2, atol=1e-9)


def test_make_reference_keeps_only_known_parameters():
    spiral = ref.make_reference(ref.ReferenceSpec("spiral", radius_m=3.0, rate_rad_s=0.3, climb_m_s=0.5))
    assert isinstance(spiral, ref.Spiral) and spiral.radius_m == 3.0 and spiral.climb_m_s == 0.5
    circle = ref.make_reference(ref.ReferenceSpec("circle", radius_m=1.0))
    assert circle.climb_m_s == 0.0  # the circle's default, not the spiral's 0.8
    line = ref.make_reference(ref.ReferenceSpec("line", speed_m_s=2.0, origin_ned_m=(1.0, 2.0, 3.0)))
    assert line.speed_m_s == 2.0 and line.origin_ned_m == (1.0, 2.0, 3.0)
    params = spiral.params()
    assert params["name"] == "spiral" and params["radius_m"] == 3.0 and params["origin_ned_m"] == [0.0, 0.0, 0.0]


def test_make_reference_rejects_bad_input():
    with pytest.raises(ConfigError, match="unknown trajectory 'loop'"):
        ref.make_reference(ref.ReferenceSpec("loop"))
    with pytest.raises(ConfigError, match="radius"):
        ref.make_reference(ref.ReferenceSpec("spiral", radius_m=-1.0))
