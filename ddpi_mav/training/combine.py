"""One law from per-axis laws (attitude per axis; the autopilot path's north, east and down)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ddpi_mav.learn.laws import ControlLaw


def combine_axes(parts: list[ControlLaw], axis_names: tuple[str, ...] = ("roll", "pitch", "yaw"), merge=None) -> ControlLaw:
    """One law from per-axis laws: bases side by side, each axis's weights in its input column.

    ``merge(exponents, weights) -> (exponents, weights)`` folds monomials the axes share (a constant).
    """
    act = np.concatenate([p.actor_exponents for p in parts])
    W = np.concatenate([p.actor_weights for p in parts])
    crit = np.concatenate([p.critic_exponents for p in parts])
    w_v = np.concatenate([p.critic_weights for p in parts])
    if merge is not None:
        act, W = merge(act, W)
        crit, w_v = merge(crit, w_v[:, None])
        w_v = w_v[:, 0]
    n_it = max(p.iterations for p in parts)
    conv = tuple({"iteration": i + 1,
                  "weight_change": max((p.convergence[i]["weight_change"] for p in parts if i < len(p.convergence)), default=0.0),
                  "residual": max((p.convergence[i]["residual"] for p in parts if i < len(p.convergence)), default=0.0)}
                 for i in range(n_it))
    axes = {name: {"iterations": p.iterations, "converged": p.converged, **p.diagnostics}
            for name, p in zip(axis_names, parts)}
    diag = {"structure": "per-axis", "axes": axes,
            "rank": sum(p.diagnostics["rank"] for p in parts), "unknowns": sum(p.diagnostics["unknowns"] for p in parts),
            "condition": max(p.diagnostics["condition"] for p in parts), "windows": min(p.diagnostics["windows"] for p in parts),
            "undetermined_terms": [t for p in parts for t in p.diagnostics["undetermined_terms"]]}
    return replace(parts[0], actor_exponents=act, actor_weights=W, critic_exponents=crit, critic_weights=w_v,
                   iterations=n_it, converged=all(p.converged for p in parts), convergence=conv, diagnostics=diag)
