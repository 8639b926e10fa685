"""What most likely made a run blow up, in words (for the status line's pause message)."""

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
