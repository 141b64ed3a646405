"""Learned control laws and the ``laws.json`` file (DESIGN §5): versioned, self-describing, no pickle.

A :class:`ControlLaw` is one loop's learned actor (and critic) on the augmented state
``X = [x - x_d, x_d]``: polynomial monomials given by their exponents, weights, the cost it
optimises and how it was trained. :class:`ControlLaws` holds the position and attitude laws
(either may be ``None``: a loop the logs could not support) and writes / reads the JSON file.

File layout::

    {"format": "ddpi-mav/laws", "version": 1,
     "position": LAW | null, "attitude": LAW | null, "meta": {...}}

Loading checks the format, the version and every shape, and raises
:class:`~ddpi_mav.errors.LawsFormatError` for anything it does not understand.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ddpi_mav.errors import LawsFormatError
from ddpi_mav.jsonsafe import finite_json
from ddpi_mav.learn.basis import PolynomialBasis, linear_gain

FORMAT = "ddpi-mav/laws"
VERSION = 1
LOOPS = ("position", "attitude")
#: augmented-state and input sizes each loop must have, per formulation
LOOP_SHAPES = {"position": (12, 3), "attitude": (12, 3)}
#: "realised": ``X = [e; x_d]`` (12), the input that acted (the double integrator, torque path);
#: "commanded" (position loop, autopilot path): ``X = [e; inner; reference]`` (18), the commanded
#: acceleration (ddpi_mav.quad.commanded_state). Files without the key are "realised".
FORMULATIONS = {"realised": {"position": 12, "attitude": 12}, "commanded": {"position": 18}}
#: the tracking-error part of every loop's augmented state (its first values)
ERROR_SIZE = 6


@dataclass(frozen=True, eq=False)
class ControlLaw:
    """One loop's learned law ``u = W' psi(X)`` on the augmented state ``X = [x - x_d, x_d]``.

    Array fields: ``actor_exponents`` (l_psi, 2n) int, ``actor_weights`` (l_psi, m),
    ``critic_exponents`` (l_phi, 2n) int, ``critic_weights`` (l_phi,), ``Q_e`` (n, n), ``R`` (m, m).
    ``hover_thrust`` (0..1) and ``accel_per_thrust_m_s2`` are set on the position law only:
    its output ``u_p`` (NED, m/s^2) maps to thrust and attitude with
    :func:`ddpi_mav.quad.cascade.thrust_attitude_from_accel` and ``hover_thrust``.
    """

    loop: str
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    input_names: tuple[str, ...]
    input_units: tuple[str, ...]
    actor_exponents: NDArray[np.int64]
    actor_weights: NDArray[np.float64]
    critic_exponents: NDArray[np.int64]
    critic_weights: NDArray[np.float64]
    Q_e: NDArray[np.float64]
    R: NDArray[np.float64]
    discount: float
    hover_thrust: float | None = None
    accel_per_thrust_m_s2: float | None = None
    yaw_d_rad: float = 0.0
    iterations: int = 0
    converged: bool = False
    convergence: tuple[dict, ...] = ()
    diagnostics: dict = field(default_factory=dict)
    logs: tuple[dict, ...] = ()
    settings: dict = field(default_factory=dict)
    formulation: str = "realised"

    def __post_init__(self) -> None:
        _check_law_shapes(self)
        try:
            actor, critic = (PolynomialBasis.from_exponents(e) for e in (self.actor_exponents, self.critic_exponents))
        except ValueError as error:
            raise LawsFormatError(f"{self.loop} law: bad basis exponents ({error})") from None
        object.__setattr__(self, "_actor", actor)
        object.__setattr__(self, "_critic", critic)

    @property
    def n_state(self) -> int:
        """Size n of the loop state: the tracking error is the first n values of the augmented state."""
        return ERROR_SIZE

    def act(self, X: ArrayLike) -> NDArray[np.float64]:
        """Input ``u`` for augmented state(s) ``X``: (2n,) -> (m,), (N, 2n) -> (N, m)."""
        X = np.asarray(X, dtype=float)
        if X.shape[-1] != len(self.state_names):
            raise ValueError(f"{self.loop} law expects {len(self.state_names)} state values, got {X.shape[-1]}")
        u = self._actor(X.reshape(-1, X.shape[-1])) @ self.actor_weights
        return u[0] if X.ndim == 1 else u

    def value(self, X: ArrayLike) -> NDArray[np.float64]:
        """Critic value ``V(X)``: (2n,) -> scalar array, (N, 2n) -> (N,)."""
        X = np.asarray(X, dtype=float)
        v = self._critic(X.reshape(-1, X.shape[-1])) @ self.critic_weights
        return v[0] if X.ndim == 1 else v

    def linear_gains(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(K, K_d)`` of the degree-one part of the actor, ``u ~ -K e - K_d x_d``; each (m, n)."""
        K = linear_gain(self._actor, self.actor_weights)
        n = self.n_state
        return K[:, :n], K[:, n:]

    def feedback_gain(self) -> NDArray[np.float64]:
        """Feedback gain ``K`` (m, n) on the tracking error: ``u ~ -K e`` (degree-one terms)."""
        return self.linear_gains()[0]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (the LAW object of the laws file)."""
        K, K_d = self.linear_gains()
        return finite_json(
            {
                "loop": self.loop,
                "state_names": list(self.state_names),
                "state_units": list(self.state_units),
                "input_names": list(self.input_names),
                "input_units": list(self.input_units),
                "actor": {"exponents": self.actor_exponents.tolist(), "weights": self.actor_weights.tolist()},
                "critic": {"exponents": self.critic_exponents.tolist(), "weights": self.critic_weights.tolist()},
                "Q_e": self.Q_e.tolist(),
                "R": self.R.tolist(),
                "lambda": self.discount,
                "hover_thrust": self.hover_thrust,
                "accel_per_thrust_m_s2": self.accel_per_thrust_m_s2,
                "yaw_d_rad": self.yaw_d_rad,
                "iterations": self.iterations,
                "converged": self.converged,
                "convergence": list(self.convergence),
                "diagnostics": self.diagnostics,
                "logs": list(self.logs),
                "settings": self.settings,
                "formulation": self.formulation,
                "feedback_gain": K.tolist(),
                "feedforward_gain": K_d.tolist(),
            }
        )

    @classmethod
    def from_dict(cls, d: Any, loop: str) -> ControlLaw:
        """Build a law from its JSON object; LawsFormatError on a missing key or bad shape."""
        if not isinstance(d, dict):
            raise LawsFormatError(f"{loop} law: expected an object, got {type(d).__name__}")
        try:
            law = cls(
                loop=_get(d, "loop", loop, str),
                state_names=tuple(_get(d, "state_names", loop, list)),
                state_units=tuple(_get(d, "state_units", loop, list)),
                input_names=tuple(_get(d, "input_names", loop, list)),
                input_units=tuple(_get(d, "input_units", loop, list)),
                actor_exponents=_int_array(_get(_get(d, "actor", loop, dict), "exponents", loop, list), loop, "actor exponents"),
                actor_weights=_array(_get(d["actor"], "weights", loop, list), loop, "actor weights", 2),
                critic_exponents=_int_array(_get(_get(d, "critic", loop, dict), "exponents", loop, list), loop, "critic exponents"),
                critic_weights=_array(_get(d["critic"], "weights", loop, list), loop, "critic weights", 1),
                Q_e=_array(_get(d, "Q_e", loop, list), loop, "Q_e", 2),
                R=_array(_get(d, "R", loop, list), loop, "R", 2),
                discount=float(_get(d, "lambda", loop, (int, float))),
                hover_thrust=_opt_float(d.get("hover_thrust"), loop, "hover_thrust"),
                accel_per_thrust_m_s2=_opt_float(d.get("accel_per_thrust_m_s2"), loop, "accel_per_thrust_m_s2"),
                yaw_d_rad=float(d.get("yaw_d_rad", 0.0)),
                iterations=int(d.get("iterations", 0)),
                converged=bool(d.get("converged", False)),
                convergence=tuple(d.get("convergence", ())),
                diagnostics=dict(d.get("diagnostics", {})),
                logs=tuple(d.get("logs", ())),
                settings=dict(d.get("settings", {})),
                formulation=str(d.get("formulation", "realised")),
            )
        except (TypeError, ValueError) as error:
            if isinstance(error, LawsFormatError):
                raise
            raise LawsFormatError(f"{loop} law: {error}") from None
        if law.loop != loop:
            raise LawsFormatError(f"law under key {loop!r} says it is the {law.loop!r} loop")
        return law


@dataclass(frozen=True)
class ControlLaws:
    """The position and attitude laws of one training run (either may be ``None``)."""

    position: ControlLaw | None = None
    attitude: ControlLaw | None = None
    meta: dict = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The whole laws file as a JSON-ready dictionary."""
        out: dict[str, Any] = {"format": FORMAT, "version": VERSION}
        for loop in LOOPS:
            law = getattr(self, loop)
            out[loop] = None if law is None else law.to_dict()
        out["meta"] = finite_json(self.meta)
        return out

    @classmethod
    def from_dict(cls, d: Any, source: str = "laws") -> ControlLaws:
        """Parse a laws file's content; LawsFormatError for unknown format/version or bad shapes."""
        if not isinstance(d, dict):
            raise LawsFormatError(f"{source}: not a laws file (top level is {type(d).__name__}, not an object)")
        if d.get("format") != FORMAT:
            raise LawsFormatError(f"{source}: unknown format {d.get('format')!r} (expected {FORMAT!r})")
        if d.get("version") != VERSION or isinstance(d.get("version"), bool):
            raise LawsFormatError(f"{source}: unsupported laws version {d.get('version')!r} (this build reads {VERSION})")
        laws = {loop: None if d.get(loop) is None else ControlLaw.from_dict(d[loop], loop) for loop in LOOPS}
        if laws["position"] is None and laws["attitude"] is None:
            raise LawsFormatError(f"{source}: holds no law (position and attitude are both null)")
        return cls(position=laws["position"], attitude=laws["attitude"], meta=dict(d.get("meta") or {}))

    def save(self, path: str | os.PathLike) -> Path:
        """Write the laws file as JSON (atomically: a temporary file, then rename)."""
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n", encoding="utf-8")
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> ControlLaws:
        """Read a laws file; LawsFormatError if it is unreadable, not JSON, or not a valid laws file."""
        try:
            text = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as error:
            raise LawsFormatError(f"{path}: cannot read laws file ({error})") from None
        try:
            content = json.loads(text)
        except json.JSONDecodeError as error:
            raise LawsFormatError(f"{path}: not a JSON laws file ({error.msg} at line {error.lineno})") from None
        return cls.from_dict(content, source=str(path))


def _check_law_shapes(law: ControlLaw) -> None:
    loop = law.loop
    if loop not in LOOP_SHAPES:
        raise LawsFormatError(f"unknown loop {loop!r} (expected one of {', '.join(LOOPS)})")
    n2, m = LOOP_SHAPES[loop]
    if law.loop not in FORMULATIONS.get(law.formulation, {}):
        raise LawsFormatError(f"{loop} law: unknown formulation {law.formulation!r} for this loop")
    n2 = FORMULATIONS[law.formulation][loop]
    checks = [
        (len(law.state_names) == n2 and len(law.state_units) == n2, f"{n2} state names and units"),
        (len(law.input_names) == m and len(law.input_units) == m, f"{m} input names and units"),
        (law.actor_exponents.ndim == 2 and law.actor_exponents.shape[1] == n2, f"actor exponents of shape (l, {n2})"),
        (law.actor_weights.shape == (law.actor_exponents.shape[0], m), f"actor weights of shape ({law.actor_exponents.shape[0]}, {m})"),
        (law.critic_exponents.ndim == 2 and law.critic_exponents.shape[1] == n2, f"critic exponents of shape (l, {n2})"),
        (law.critic_weights.shape == (law.critic_exponents.shape[0],), f"critic weights of shape ({law.critic_exponents.shape[0]},)"),
        (law.Q_e.shape == (ERROR_SIZE, ERROR_SIZE), f"Q_e of shape ({ERROR_SIZE}, {ERROR_SIZE})"),
        (law.R.shape == (m, m), f"R of shape ({m}, {m})"),
        (bool(np.all(law.actor_exponents >= 0)) and bool(np.all(law.critic_exponents >= 0)), "non-negative exponents"),
        (all(np.all(np.isfinite(a)) for a in (law.actor_weights, law.critic_weights, law.Q_e, law.R)), "finite weights"),
        (math.isfinite(law.discount) and law.discount >= 0, "lambda >= 0"),
    ]
    if loop == "position":
        checks.append((law.hover_thrust is not None and 0 < law.hover_thrust < 1, "hover_thrust in (0, 1)"))
    for ok, need in checks:
        if not ok:
            raise LawsFormatError(f"{loop} law: inconsistent shapes or values (needs {need})")


def _get(d: dict, key: str, loop: str, kind: type | tuple[type, ...]) -> Any:
    if key not in d:
        raise LawsFormatError(f"{loop} law: missing {key!r}")
    if not isinstance(d[key], kind) or isinstance(d[key], bool):
        raise LawsFormatError(f"{loop} law: {key!r} has the wrong type ({type(d[key]).__name__})")
    return d[key]


def _array(value: list, loop: str, what: str, ndim: int) -> NDArray[np.float64]:
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise LawsFormatError(f"{loop} law: {what} is not a numeric array") from None
    if a.ndim != ndim and a.size > 0:
        raise LawsFormatError(f"{loop} law: {what} must be {ndim}-dimensional, got shape {a.shape}")
    return a.reshape((0,) * ndim) if a.size == 0 else a


def _int_array(value: list, loop: str, what: str) -> NDArray[np.int64]:
    a = _array(value, loop, what, 2)
    if not np.all(a == np.round(a)):
        raise LawsFormatError(f"{loop} law: {what} must be integers")
    return a.astype(np.int64)


def _opt_float(value: Any, loop: str, what: str) -> float | None:
    if value is None:
        return None
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        raise LawsFormatError(f"{loop} law: {what} must be a number")
    return float(value)
