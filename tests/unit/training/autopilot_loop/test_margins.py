"""The margins of a position law on an inner-loop model (ddpi_mav/training/autopilot_loop/margins.py): each margin against what it
claims, the plant perturbed by exactly that much."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import cont2discrete

from ddpi_mav.training.autopilot_loop import inner_model, margins, stability

WN, ZETA, DRAG, H = 11.0, 0.6, 1.0, 0.008
K_STAR = (9.94, 9.98, 1.12, 0.066)  # the optimum for this inner loop (docs/autopilot_loop.md section 1)


def _arx(delay_steps: int, order: int = 8, wn: float = WN, gain: float = 1.0, h: float = H) -> inner_model.InnerModel:
    """The ZOH discretisation (``h`` s) of gain wn^2 / (s^2 + 2 zeta wn s + wn^2) as an ARX(order, order),
    ``delay_steps`` late."""
    num, den, _ = cont2discrete(([wn**2], [1.0, 2 * ZETA * wn, wn**2]), h, method="zoh")
    b, a = gain * np.ravel(num)[-2:], np.ravel(den)
    pad = [0.0] * (order - 2)
    return inner_model.InnerModel(order, delay_steps, np.array([-a[1], -a[2], *pad, b[0], b[1], *pad, 0.0]), 0.0)


@pytest.mark.parametrize("gains", [K_STAR, (4.0, 4.0, 0.0, 0.0), (9.94, 10.94, 0.0, 0.0), (10.0, 10.0, -1.3, -0.1)])
@pytest.mark.parametrize("delay_steps", [0, 5, 10])
def test_the_closed_loop_is_the_stability_checks(gains, delay_steps):
    A, B, F = margins.open_loop(_arx(delay_steps), H, DRAG, gains)
    radius = float(np.abs(np.linalg.eigvals(A + np.outer(B, F))).max())
    assert radius == pytest.approx(stability.closed_loop_radius(_arx(delay_steps), H, DRAG, gains), abs=1e-12)


def test_the_gain_margin_is_where_the_scaled_plant_turns_unstable():
    m = margins.axis_margins(_arx(5), H, DRAG, K_STAR)
    assert 1.0 < m.gain_upper < 20.0
    radius = lambda g: stability.closed_loop_radius(_arx(5, gain=g), H, DRAG, K_STAR)  # noqa: E731
    assert radius(m.gain_upper * 0.99) < 1.0 < radius(m.gain_upper * 1.01)
    if m.gain_lower > 0:
        assert radius(m.gain_lower * 1.01) < 1.0 < radius(m.gain_lower * 0.99)


def test_the_delay_margin_is_where_extra_dead_time_turns_the_loop_unstable():
    m = margins.axis_margins(_arx(5), H, DRAG, K_STAR)
    steps = m.delay_s / H
    assert 1.0 < steps < 20.0 and 0 < m.crossover_rad_s < 30.0
    # whole samples: the phase margin over the crossover is exact for a pure delay at that crossover
    assert stability.closed_loop_radius(_arx(5 + int(np.floor(steps))), H, DRAG, K_STAR) < 1.0
    assert stability.closed_loop_radius(_arx(5 + int(np.ceil(steps)) + 1), H, DRAG, K_STAR) > 1.0


def test_a_stable_law_without_margin_fails_and_says_which_margin():
    """K* on its inner loop with 40 ms dead time keeps the requirement; with 128 ms it is still stable (radius 0.9989
    per 8 ms, like the law that oscillated on PX4) but the margins are gone, and the reason names the figures."""
    need = margins.Requirement()
    good = margins.axis_margins(_arx(5), H, DRAG, K_STAR)
    assert good.shortfall(need) is None, good.summary()
    assert good.gain_upper > 3.0 and good.delay_s > 0.08 and good.damping > 0.4
    late = margins.axis_margins(_arx(16), H, DRAG, K_STAR)
    assert 0.998 < late.radius < 1.0
    assert late.gain_upper < 1.1 and late.delay_s < 0.01 and late.damping < 0.02
    assert late.shortfall(need) == f"gain margin x{late.gain_upper:.2f} (needs x1.4)"
    assert late.shortfall(margins.Requirement(gain_upper=1.0)).startswith("delay margin 4 ms at 10.4 rad/s crossover")


def test_an_unstable_law_reports_its_radius():
    m = margins.axis_margins(_arx(10, wn=5.0), H, DRAG, (20.0, 12.0, 0.0, 0.0))
    assert m.radius > 1.0
    assert m.shortfall(margins.Requirement()).startswith("unstable")


def test_the_least_damped_pole_is_the_continuous_ones():
    """No dead time, no inner-state feedback: the discrete closed loop's least damped pole is the continuous closed
    loop's (the sample-and-hold costs a few % at 8 ms)."""
    gains = (4.0, 4.0, 0.0, 0.0)
    zeta, wn = margins.least_damping(*margins.open_loop(_arx(0), H, DRAG, gains), H)
    A = np.array([[0, 1, 0, 0], [0, -DRAG, 1, 0], [0, 0, 0, 1], [0, 0, -WN**2, -2 * ZETA * WN]], float)
    s = np.linalg.eigvals(A - np.outer([0, 0, 0, WN**2], [*gains]))
    k = np.argmin(-s.real / np.abs(s))
    assert zeta == pytest.approx(-s[k].real / abs(s[k]), rel=0.05)
    assert wn == pytest.approx(abs(s[k]), rel=0.05)


def _lagged_law_fit():
    """``fit(settings)``: north's law learned by policy iteration from 15 s of the lagged plant without dead time
    (test_commanded.py), and the ARE's gains for the same settings."""
    from test_commanded import _lagged_flight

    from ddpi_mav.learn import Trajectory
    from ddpi_mav.training.autopilot_loop import fit as commanded_fit

    t, X, U = _lagged_flight(0, offset=0.0, seconds=15.0)
    gains = (np.full(3, 4.0), np.full(3, 4.0))
    return lambda s: commanded_fit.fit_axis([Trajectory(t, X, U)], s, gains, 0, lambda m: None)


def test_train_lowers_the_bandwidth_until_the_margins_hold_and_refuses_when_none_does():
    """The default cost's law (policy iteration on the lagged plant) checked on that plant seen 120 ms late (10 ms
    samples) is stable but misses the margins; learned again from the same data with R x2 it keeps them, and says so.
    Seen later still it is unstable, and learned again alike. Against a requirement no factor meets, the error names
    the margin and the figures."""
    from ddpi_mav.errors import DdpiError
    from ddpi_mav.quad import loop_settings as loops
    from ddpi_mav.training.autopilot_loop import bandwidth

    h, fit, lines = 0.01, _lagged_law_fit(), []
    settings = loops.DEFAULTS["position"]
    model = _arx(12, h=h)
    first = margins.axis_margins(model, h, DRAG, margins.axis_gains(*fit(settings).linear_gains(), 0))
    assert first.radius < 1.0 and first.shortfall(margins.Requirement()).startswith("gain margin x1.0")
    check = lambda law: stability.check_stability(law, [model], h, DRAG, lines.append)  # noqa: E731
    law, radii, diag = bandwidth.fit_with_margins(fit, check, settings, [model], h, DRAG, lines.append)
    assert diag["r_factor"] == 2.0 and radii["north"] < 1.0
    assert law.R[0, 0] == 2.0 * settings.R[0] and law.R[2, 2] == settings.R[2]
    assert diag["axes"]["north"]["delay_s"] >= 0.03 and diag["axes"]["north"]["gain_upper"] >= 1.4
    assert any(line.startswith("position loop: north gain margin x1.0") for line in lines)
    assert any("learned with R x2 on north and east" in line for line in lines)
    # seen 160 ms late the default cost's law is unstable there (radius 1.0068): learned again too, R x4 keeps the margins
    lines.clear()
    law, _, diag = bandwidth.fit_with_margins(fit, check, settings, [_arx(16, h=h)], h, DRAG, lines.append)
    assert diag["r_factor"] == 4.0 and lines[0].endswith("north unstable (spectral radius 1.00675 per sample)")
    with pytest.raises(DdpiError, match=r"even with R x16: north delay margin 4\d\d ms at 2.5 rad/s "
                                                          r"crossover \(needs 1000 ms\)$"):
        bandwidth.fit_with_margins(fit, check, settings, [_arx(20, h=h)], h, DRAG, lines.append,
                                   margins.Requirement(delay_s=1.0))
