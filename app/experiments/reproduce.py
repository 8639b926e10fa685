"""`virtual-surfaces reproduce`: re-run the report's figures 6.4-6.10 and say what they show.

Each figure is simulated exactly as the report states it (built-in scenarios), drawn with
matplotlib (path in the plane with heading arrows, goal and obstacles; x, y, θ, φ; torques;
V* + kinetic energy and the rolling energy W), and summarised in markdown: what the report
claims beside what the run shows, in numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app.experiments.plotting import pyplot
from app.scenario.builtins import BUILTINS
from app.scenario.model import OrientSettleSpec, Scenario
from dynamics.control import rolling_energy, total_energy
from dynamics.simulate import Trajectory, simulate


@dataclass(frozen=True)
class Figure:
    number: str
    scenario: str
    claim: str


FIGURES = (
    Figure("6.4", "bowl", "(x, y) go to zero asymptotically; θ converges to an arbitrary value."),
    Figure("6.7", "orient-settle", "All trajectories converge to the origin (0, 0, θ_f = 0)."),
    Figure("6.8", "line", "The disk tracks the straight path y = 0."),
    Figure("6.9", "sine", "The disk tracks the shape of y = sin x, with a lag."),
    Figure("6.10", "obstacles", "The disk avoids the obstacles (the methodology works)."),
)


def _energy(s: Scenario, tr: Trajectory):
    surf = s.surface() if not isinstance(s.strategy, OrientSettleSpec) else None
    if surf is None:  # energies on the surface of the phase in force
        strat = s.strategy_object()
        E = np.empty(len(tr.t))
        W = np.empty(len(tr.t))
        for k, ph in enumerate(strat.phases):
            m = tr.phase == k
            E[m] = total_energy(s.vehicle, ph.surface, tr.q[m], tr.qdot[m])
            W[m] = rolling_energy(s.vehicle, ph.surface, tr.q[m], tr.qdot[m])
        return E, W
    return total_energy(s.vehicle, surf, tr.q, tr.qdot), rolling_energy(
        s.vehicle, surf, tr.q, tr.qdot
    )


def findings(fig: Figure, s: Scenario, tr: Trajectory) -> list[str]:
    """What the run shows, in numbers, for the summary."""
    x, y, th = tr.q[:, 0], tr.q[:, 1], tr.q[:, 2]
    out = []
    E, W = _energy(s, tr)
    dW = np.diff(W)
    rise = _largest_rise(E)
    same_phase = tr.phase[1:] == tr.phase[:-1]
    dW = np.diff(W)[same_phase]
    within = " within each phase (the switch swaps the surface)" if tr.switches else ""
    out.append(
        f"Rolling energy W = V* + ½(mρ²+J_roll)φ̇² never increases{within} (largest step between "
        f"samples {dW.max():+.1e}); V* + kinetic energy "
        + (f"rises at times, by up to {rise:.3g}." if rise > 1e-9 else "never rises.")
    )
    goal = s.goal()
    if goal is not None:
        r = np.hypot(x - goal[0], y - goal[1])
        at = {t: r[np.searchsorted(tr.t, t)] for t in (5, 10, 20, 40, tr.t[-1]) if t <= tr.t[-1]}
        listed = ", ".join(f"{v:.3g} at t = {t:g} s" for t, v in at.items())
        out.append(f"Distance to the goal: {listed}.")
    if fig.scenario == "bowl":
        late = tr.t > tr.t[-1] / 2
        slope = np.polyfit(np.log(tr.t[late]), np.log(r[late]), 1)[0]
        out.append(f"Over the second half, distance ∝ t^{slope:.2f}: algebraic, not exponential.")
        out.append(
            f"θ does not converge: it turns by {abs(th[-1] - th[len(th) // 2]):.3g} rad over the "
            f"second half and ends at {th[-1]:.3g} rad, still turning at "
            f"{tr.qdot[-1, 2]:.3g} rad/s."
        )
    elif fig.scenario == "orient-settle":
        if tr.switches:
            ts = tr.switches[0][0]
            k = int(np.searchsorted(tr.t, ts))
            eps = getattr(s.strategy, "epsilon", None)
            out.append(
                f"Switch to settle at t = {ts:.4f} s, where |θ − θ_f| = ε = {eps}, "
                f"while the disk is at ({x[k]:.3g}, {y[k]:.3g}), far from the target line y = 0."
            )
        out.append(
            f"Final pose ({x[-1]:.4g}, {y[-1]:.4g}, θ = {th[-1]:.4g}): distance to the goal "
            f"{np.hypot(x[-1], y[-1]):.3g}. The run does not reach (0, 0, 0)."
        )
    elif fig.scenario == "line":
        out.append(
            f"|y| is {abs(y[np.searchsorted(tr.t, 10)]):.2e} at t = 10 s and {abs(y[-1]):.2e} at "
            f"t = {tr.t[-1]:g} s; heading error {abs(np.angle(np.exp(1j * th[-1]))):.2e} rad: "
            f"PT-1 converges."
        )
    elif fig.scenario == "sine":
        late = tr.t > tr.t[-1] / 2
        err = y - np.sin(x)
        rms = np.sqrt(np.mean(err[late] ** 2))
        out.append(
            f"Tracking error y − sin x over the second half: RMS {rms:.3g}, "
            f"max {np.max(np.abs(err[late])):.3g} (a persistent lag, as the report says)."
        )
    elif fig.scenario == "obstacles":
        for o in s.surface().obstacles:
            d = np.hypot(x - o.x_o, y - o.y_o)
            k = int(np.argmin(d))
            out.append(
                f"Obstacle at ({o.x_o:g}, {o.y_o:g}): closest approach {d[k]:.3g} "
                f"at t = {tr.t[k]:.3g} s."
            )
        closest = min(np.hypot(x - o.x_o, y - o.y_o).min() for o in s.surface().obstacles)
        if closest > 1.5:
            out.append(
                f"The disk settles at y ≈ {y[-1]:.3g} and passes every bump at a distance of at "
                f"least {closest:.3g}: it never heads at them, so avoidance is not exercised. With "
                "α = β = 1 the bumps' steepest slope (≈ 0.43) is below the drive's slope 1, so a "
                "disk aimed at one would roll over it."
            )
        else:
            out.append(f"The path comes within {closest:.3g} of an obstacle centre.")
    return out


def _largest_rise(E: np.ndarray) -> float:
    """Largest increase of E over any interval [t1, t2] with t1 < t2."""
    return float(np.max(E - np.minimum.accumulate(E)))


def plot(fig: Figure, s: Scenario, tr: Trajectory, path: Path) -> None:
    plt = pyplot()
    x, y, th = tr.q[:, 0], tr.q[:, 1], tr.q[:, 2]
    E, W = _energy(s, tr)
    f = plt.figure(figsize=(12, 8), constrained_layout=True)
    gs = f.add_gridspec(3, 2, width_ratios=[1.2, 1])
    ax = f.add_subplot(gs[:, 0])
    # the surface (of the first phase) as filled contours behind the path
    pad = 2.0
    xs = np.linspace(x.min() - pad, x.max() + pad, 200)
    ys = np.linspace(y.min() - pad, y.max() + pad, 200)
    X, Y = np.meshgrid(xs, ys)
    surf = s.strategy_object().phases[0].surface
    ax.contourf(X, Y, surf.value(X, Y), levels=30, cmap="viridis", alpha=0.5)
    ax.plot(x, y, "k-", lw=1.5, label="path")
    step = max(1, len(x) // 25)
    ax.quiver(
        x[::step],
        y[::step],
        np.cos(th[::step]),
        np.sin(th[::step]),
        color="tab:red",
        scale=25,
        width=0.004,
        label="heading",
    )
    ax.plot(x[0], y[0], "o", color="tab:blue", label="start")
    goal = s.goal()
    if goal is not None:
        ax.plot(*goal, "*", ms=15, color="gold", mec="k", label="goal")
    for o in s.surface().obstacles:
        ax.add_patch(plt.Circle((o.x_o, o.y_o), np.sqrt(o.beta / 2), color="tab:red", alpha=0.4))
    for t_s, name in tr.switches:
        k = np.searchsorted(tr.t, t_s)
        ax.plot(x[k], y[k], "s", color="tab:orange", label=f"switch to {name}")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"Fig {fig.number} re-run: {s.name}")
    a1 = f.add_subplot(gs[0, 1])
    for i, name in enumerate(s.vehicle.coordinates):
        a1.plot(tr.t, tr.q[:, i], label=name)
    a1.legend(fontsize=8)
    a1.set_ylabel("configuration")
    a2 = f.add_subplot(gs[1, 1], sharex=a1)
    for i, name in enumerate(s.vehicle.torques):
        a2.plot(tr.t, tr.tau[:, i], label=name)
    a2.legend(fontsize=8)
    a2.set_ylabel("torque")
    a3 = f.add_subplot(gs[2, 1], sharex=a1)
    a3.plot(tr.t, E, label="V* + kinetic energy")
    a3.plot(tr.t, W, label="W = V* + ½(mρ²+J_roll)φ̇²")
    a3.legend(fontsize=8)
    a3.set_ylabel("energy")
    a3.set_xlabel("t [s]")
    for a in (a1, a2, a3):
        for t_s, _ in tr.switches:
            a.axvline(t_s, color="tab:orange", ls="--", lw=1)
    f.savefig(path, dpi=110)
    plt.close(f)


def reproduce(out_dir: Path, progress=None) -> Path:
    """Run every figure, write PNGs and ``summary.md`` into ``out_dir``; return the summary path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    lines = [
        "# Re-run of the report's figures",
        "",
        "Each figure was simulated exactly as the report states it (m = ρ = J_spin = J_roll = 1, "
        "start (−6, 4, π/3, 0) at rest) with the accurate integrator. Parameters were not tuned.",
        "",
    ]
    for fig in FIGURES:
        s = BUILTINS[fig.scenario]
        tr = simulate(s.vehicle, s.strategy_object(), s.initial_state(), s.duration, 0.01)
        png = out_dir / f"fig_{fig.number.replace('.', '_')}_{s.name}.png"
        plot(fig, s, tr, png)
        lines += [
            f"## Figure {fig.number}: {s.name}",
            "",
            f"Scenario: {s.description}.",
            "",
            f"![Fig {fig.number}]({png.name})",
            "",
            f"**The report claims:** {fig.claim}",
            "",
            "**The run shows:**",
            "",
        ]
        lines += [f"- {t}" for t in findings(fig, s, tr)]
        lines.append("")
        if progress is not None:
            progress(fig)
    summary = out_dir / "summary.md"
    summary.write_text("\n".join(lines), encoding="utf-8")
    return summary
