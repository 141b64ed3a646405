import json

import numpy as np
import pytest

from ddpi_mav.errors import LawsFormatError
from ddpi_mav.learn import PolynomialBasis
from ddpi_mav.learn.laws import FORMAT, VERSION, ControlLaw, ControlLaws


def make_law(loop="position", seed=0, **over):
    rng = np.random.default_rng(seed)
    actor, critic = PolynomialBasis(12, (1,)), PolynomialBasis(12, (2,))
    kw = dict(
        loop=loop,
        state_names=tuple(f"x{i}" for i in range(12)),
        state_units=("m",) * 12,
        input_names=("a", "b", "c"),
        input_units=("m/s^2",) * 3,
        actor_exponents=actor.exponents.copy(),
        actor_weights=rng.normal(size=(actor.n_features, 3)),
        critic_exponents=critic.exponents.copy(),
        critic_weights=rng.normal(size=critic.n_features),
        Q_e=100 * np.eye(6),
        R=np.eye(3),
        discount=0.01,
        hover_thrust=0.5003 if loop == "position" else None,
        iterations=5,
        converged=True,
        convergence=({"iteration": 1, "weight_change": 0.5, "residual": 1e-3},),
        diagnostics={"rank": 84, "unknowns": 114, "condition": float("inf")},
        logs=({"path": "a.mcap", "sha256": "00" * 32},),
    )
    kw.update(over)
    return ControlLaw(**kw)


def test_round_trip_is_exact(tmp_path):
    laws = ControlLaws(position=make_law(), attitude=make_law("attitude", 1), meta={"software_version": "x"})
    path = laws.save(tmp_path / "laws.json")
    back = ControlLaws.load(path)
    X = np.random.default_rng(5).normal(size=(7, 12))
    for loop in ("position", "attitude"):
        a, b = getattr(laws, loop), getattr(back, loop)
        np.testing.assert_array_equal(a.actor_weights, b.actor_weights)
        np.testing.assert_array_equal(a.act(X), b.act(X))
        np.testing.assert_array_equal(a.value(X), b.value(X))
        assert a.act(X[0]).shape == (3,)
    assert back.position.hover_thrust == 0.5003 and back.attitude.hover_thrust is None
    assert back.position.diagnostics["condition"] is None  # JSON has no inf: stored as null
    assert json.loads(path.read_text())["format"] == FORMAT


def test_act_is_the_linear_law_and_gains_match():
    law = make_law()
    X = np.random.default_rng(1).normal(size=(4, 12))
    np.testing.assert_allclose(law.act(X), X @ law.actor_weights, rtol=1e-12)  # degree-1 exponents in order
    K, K_d = law.linear_gains()
    np.testing.assert_allclose(K, -law.actor_weights[:6].T)
    np.testing.assert_allclose(K_d, -law.actor_weights[6:].T)
    np.testing.assert_allclose(law.feedback_gain(), K)


def test_a_null_loop_is_none(tmp_path):
    ControlLaws(position=make_law()).save(tmp_path / "l.json")
    assert ControlLaws.load(tmp_path / "l.json").attitude is None


def _write(tmp_path, content):
    path = tmp_path / "bad.json"
    path.write_text(content if isinstance(content, str) else json.dumps(content))
    return path


@pytest.mark.parametrize(
    "mutate, words",
    [
        (lambda d: d.update(format="something/else"), "unknown format"),
        (lambda d: d.update(version=VERSION + 1), "unsupported laws version"),
        (lambda d: d.update(version=True), "unsupported laws version"),
        (lambda d: d.update(position=None, attitude=None), "holds no law"),
        (lambda d: d["position"]["actor"].update(weights=[[1.0, 2.0, 3.0]]), "actor weights"),
        (lambda d: d["position"].update(R=[[1.0]]), "R of shape"),
        (lambda d: d["position"].update(state_names=["a"]), "state names"),
        (lambda d: d["position"].pop("critic"), "missing 'critic'"),
        (lambda d: d["position"].update(hover_thrust=1.5), "hover_thrust"),
        (lambda d: d["position"]["actor"].update(exponents=[[0.5] * 12] * 12), "integers"),
        (lambda d: d["position"].update(loop="attitude"), "says it is"),
    ],
)
def test_load_refuses_what_it_does_not_understand(tmp_path, mutate, words):
    d = ControlLaws(position=make_law()).to_dict()
    mutate(d)
    with pytest.raises(LawsFormatError, match=words):
        ControlLaws.load(_write(tmp_path, d))


def test_not_json_and_missing_file(tmp_path):
    with pytest.raises(LawsFormatError, match="not a JSON laws file"):
        ControlLaws.load(_write(tmp_path, "{not json"))
    with pytest.raises(LawsFormatError, match="cannot read"):
        ControlLaws.load(tmp_path / "missing.json")
    with pytest.raises(LawsFormatError, match="not a laws file"):
        ControlLaws.load(_write(tmp_path, [1, 2]))


def test_constructing_an_inconsistent_law_raises():
    with pytest.raises(LawsFormatError):
        make_law(actor_weights=np.zeros((5, 3)))
    with pytest.raises(LawsFormatError, match="unknown loop"):
        make_law(loop="yaw")
