"""What most likely made a run blow up, or holds it short of its goal, in words (for the status
line)."""

from __future__ import annotations

import math

from app.scenario.model import Scenario
from dynamics.simulate import LIVE_DT as DT
from dynamics.strategies import Strategy


def likely_cause(scenario: Scenario, strategy: Strategy) -> str:
    """What in the scenario most likely made the integration blow up, in words.

    The heading obeys J θ̈ = −a θ̇ + τ*(θ): RK4 at the live step dt is unstable once a·dt/J or
    √(K/J)·dt passes about 2.8 (K the heading's stiffness, K* or K_θ), so those come first.
    """
    causes = []
    v = scenario.vehicle
    spin = getattr(v, "J_spin", getattr(v, "I_body", 1.0))
    name = "J_spin" if hasattr(v, "J_spin") else "I_body"
    for p in strategy.phases:
        g = p.gains
        damping = max(g.a, getattr(p.heading, "b", 0.0))
        stiffness = max(abs(g.K_star), getattr(p.heading, "K_theta", 0.0))
        if damping * DT / spin > 2.5:
            causes.append(
                f"the heading's time constant {name}/a = {spin / damping:.2g} s is shorter than "
                f"the step {DT:g} s ({name} = {spin:g} is small for a = {damping:g})"
            )
        elif math.sqrt(stiffness / spin) * DT > 2.5:
            causes.append(
                f"the heading's period 2π√({name}/K) = "
                f"{2 * math.pi * math.sqrt(spin / stiffness):.2g} s is too short for the step "
                f"{DT:g} s ({name} = {spin:g}, K = {stiffness:g})"
            )
        if causes:
            break
    for p in strategy.phases if not causes else ():
        g = p.gains
        if abs(g.K_star) / max(spin, 1e-12) > 1e4:
            causes.append(f"K* = {g.K_star:g} is large for the spin inertia {spin:g}")
        if g.a / max(spin, 1e-12) > 1e4:
            causes.append(f"a = {g.a:g} is large for the spin inertia {spin:g}")
    for o in scenario.surface().obstacles:
        if abs(o.alpha) / o.beta > 1e3:
            causes.append(f"an obstacle with alpha = {o.alpha:g}, beta = {o.beta:g} is very steep")
            break
    return "; ".join(dict.fromkeys(causes)) or "a gain or a surface too steep for the step"


CANCEL = 0.3
"""|∇V*| below this share of the largest term's slope: the terms' slopes cancel there."""


def cancels(surface, x: float, y: float) -> bool:
    """Whether the terms' slopes cancel at (x, y): a critical point of V* made by several."""
    gx = gy = 0.0
    largest = 0.0
    for term in surface.terms:
        tx, ty = term.gradient_at(x, y)
        gx, gy = gx + tx, gy + ty
        largest = max(largest, math.hypot(tx, ty))
    return math.hypot(gx, gy) < CANCEL * largest


def why_stuck(surface, x: float, y: float, goal: tuple[float, float]) -> str:
    """Which terms of V* hold the vehicle at (x, y), in words: each term's push toward the goal
    is −∇V_term·u (u the unit vector to the goal); where the vehicle makes no progress the
    pushes cancel, and the strongest one against names what to move."""
    ux, uy = goal[0] - x, goal[1] - y
    d = math.hypot(ux, uy)
    if d == 0.0:
        return ""
    ux, uy = ux / d, uy / d
    pushes = []
    for term in surface.terms:
        gx, gy = term.gradient_at(x, y)
        pushes.append((-(gx * ux + gy * uy), term))
    if not pushes:
        return ""
    back, against = min(pushes, key=lambda p: p[0])
    on, pulling = max(pushes, key=lambda p: p[0])
    if back >= 0.0 or on <= 0.0:
        return ""
    return (
        f"the {_named(against)} pushes back ({-back:.2g}) as the {_named(pulling)} pulls "
        f"({on:.2g}): move or lower it"
    )


SHORT = {
    "obstacle": "bump",
    "curve_drive": "path's drive",
    "curve": "path's trough",
    "goal": "goal bowl",
    "barrier": "keep-out barrier",
    "line": "line trough",
    "path": "path trough",
    "drive": "drive",
}
"""Each term kind in a few words (the status line has one line for this)."""


def _named(term) -> str:
    label = SHORT.get(term.kind, term.kind)
    at = getattr(term, "x_o", None), getattr(term, "y_o", None)
    return f"{label} at ({at[0]:.3g}, {at[1]:.3g})" if at[0] is not None else label
