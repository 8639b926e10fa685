"""The tables the compiled closed loop (:mod:`dynamics.compiled`) reads, made from a vehicle
and a strategy: the vehicle's row (P_v, P_ω, c_G, c_T, M), each phase's terms and law, its
switch; and the engine's state rows, to and from the live loop's (q, q̇).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from dynamics.control import HeadingPotential, PathHeading
from dynamics.kernels.closest import WARM
from dynamics.strategies import Descent, OrientSettle, Park
from dynamics.trig import sincos, sincos_array
from dynamics.vehicles import RollingDisk, TwoWheeledRobot

X, Y, TH, A1, A2, U1, U2, C, S = range(9)
ROWS = 9
"""The engine's state rows: x, y, θ, a₁, a₂, u₁, u₂, cos θ, sin θ."""

GOAL, LINE, PATH_LINE, PATH_SINE, DRIVE, BUMP, BARRIER, CURVE, CURVE_DRIVE, MOVING = range(10)
LANE_ONLY = (MOVING,)
"""Term kinds the block kernel does not write (a fleet's moving barriers: their centres are
set lane by lane before each step)."""
WIDTH = 8
"""Numbers per term in a surface's table: its kind, then up to seven parameters."""

NO_SWITCH, ALIGNED, ON_LINE_STOPPED, ALIGNED_STILL = range(4)
"""Switching functions g of a phase (its rise through zero ends the phase): none (the last
phase), Orient-Settle's cos(θ − θ_f) − cos ε, park's approach and turn ends."""

LAW = 20
"""Numbers per phase in the law table (see :func:`law_row`)."""

HEADER = 20
"""Numbers in a curve's header (:meth:`surfaces.curve.Curve.kernel_tables`)."""


class Curves:
    """The curves a strategy's terms and heading laws use, each once (a path's trough, drive
    and heading law share one), numbered in the order first met."""

    def __init__(self) -> None:
        self.found: list = []

    def index(self, curve) -> int | None:
        """The curve's number (None: it gives no tables for the compiled loop)."""
        for k, c in enumerate(self.found):
            if c is curve:
                return k
        if not hasattr(curve, "kernel_tables"):
            return None
        self.found.append(curve)
        return len(self.found) - 1

    def tables(self) -> tuple[NDArray, NDArray]:
        """(headers (curves, HEADER), every curve's numbers in one array), offsets shifted."""
        headers, flats, at = [], [], 0
        for curve in self.found:
            header, flat = curve.kernel_tables()
            header = header.copy()
            header[[6, 7, 9, 11, 12, 18, 19]] += at  # its offsets into the one array
            headers.append(header)
            flats.append(flat)
            at += len(flat)
        head = np.array(headers) if headers else np.zeros((0, HEADER))
        return np.ascontiguousarray(head), np.concatenate([np.zeros(1), *flats])[1:].copy()


class Moving:
    """The moving barriers of a fleet's surfaces (:class:`surfaces.moving.MovingBarriers`,
    one barrier a row) and where each row's centre comes from: ``sources[id(term)]`` gives,
    barrier by barrier, the vehicle (its lane, ≥ 0) or the mover (−1 − its number)."""

    def __init__(self, sources: dict[int, list[int]] | None = None) -> None:
        self.sources = sources or {}
        self.rows: list[tuple] = []
        self.source: list[int] = []
        """By row: the vehicle lane or −1 − mover number its centre is set from."""

    def add(self, term) -> list[tuple] | None:
        """The term's rows (R, R + w, 10⁻³ w, 1/w, −2 strength, centre), None if its sources
        are unknown (a moving barrier outside a fleet)."""
        src = self.sources.get(id(term))
        if src is None:
            return None
        shape = zip(
            term.radius.tolist(), term.width.tolist(), term.strength.tolist(), src, strict=True
        )
        out = []
        for R, w, k, j in shape:
            out.append((MOVING, R, R + w, 1e-3 * w, 1.0 / w, -2.0 * k, 0.0, 0.0))
            self.source.append(j)
        return out


def term_table(
    surface, curves: Curves | None = None, moving: Moving | None = None
) -> NDArray | None:
    """The surface's terms as rows of the table, or None if one is not supported (curve
    terms need ``curves``, which numbers their curves; moving barriers ``moving``, which
    knows their sources)."""
    names = ("obstacles", "plain_terms", "barriers")
    if not all(hasattr(surface, name) for name in names):
        return None  # not a sum of terms
    rows: list[tuple] = []
    for t in (term for name in names for term in getattr(surface, name)):
        kind = t.kind
        if kind == "moving":
            more = None if moving is None else moving.add(t)
            if more is None:
                return None
            rows.extend(more)
            continue
        if kind in ("curve", "curve_drive"):
            k = None if curves is None else curves.index(t.curve)
            if k is None:
                return None
            if kind == "curve":
                rows.append((CURVE, k, t.weight))
            else:  # (−w c, ease length, where easing starts, a u short of it)
                ell, ease_from, u_from = t._easing
                rows.append((CURVE_DRIVE, k, -t.weight * t.c, ell, ease_from, u_from))
            continue
        if kind == "goal":  # (1/δ², δ = max_slope / weight: the cone's r²/δ² without a division)
            d = t.max_slope / t.weight if t.max_slope else 0.0
            rows.append((GOAL, t.x_f, t.y_f, t.weight, t.max_slope, 1.0 / (d * d) if d else 0.0))
        elif kind == "line":  # sin β, cos β once (as gradient_at computes them)
            b = t.beta
            rows.append((LINE, t.x_f, t.y_f, t.weight, t.max_slope, 0.0, math.sin(b), math.cos(b)))
        elif kind == "path" and t.shape == "line":
            rows.append((PATH_LINE, t.y0, t.weight))
        elif kind == "path":
            rows.append((PATH_SINE, t.y0, t.amplitude, t.wavenumber, t.weight))
        elif kind == "drive":  # its constant gradient, as gradient_at computes it
            k = t.weight * t.c
            rows.append((DRIVE, -k * math.cos(t.gamma), -k * math.sin(t.gamma)))
        elif kind == "obstacle":  # truncated at the radius the obstacle index uses
            h = abs(t.weight * t.alpha)
            R = type(t)(alpha=2 * h, beta=t.beta).radius()  # its default tolerance, as there
            amp, b = 0.5 * t.weight * t.alpha, t.beta  # (−1/β and −2 amp/β: no division a lane)
            rows.append((BUMP, t.x_o, t.y_o, amp, b, R * R, -1.0 / b, -2.0 * amp / b))
        elif kind == "barrier":
            rows.append((BARRIER, t.x_o, t.y_o, t.radius, t.width, t.strength))
        else:
            return None
    out = np.zeros((len(rows), WIDTH))
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


def vehicle_row(vehicle) -> NDArray | None:
    """(P_v, P_ω, c_G, c_T, M) of the vehicle as 12 numbers, or None for another vehicle.

    The robot's c_G, c_T are its matching (6.2.7) in closed form. On D, P_D(G⁻¹ B τ) =
    P_D(G⁻¹ F) holds exactly when (Bτ)(X_b) = F(X_b) for the frame X1, X2 of D (5.2.10);
    B^T X1 = (1, 0) and B^T X2 = (0, 1), so τ_R = F(X1) and τ_L = F(X2):

        τ_R = −(ρ/2)(V_x cos θ + V_y sin θ) + (ρ/d) τ* − a ψ̇_R,
        τ_L = −(ρ/2)(V_x cos θ + V_y sin θ) − (ρ/d) τ* − a ψ̇_L,

    with F = −dV* + τ* dθ − a(ψ̇_R dψ_R + ψ̇_L dψ_L) the virtual force
    (:func:`dynamics.control.virtual_force`). M is the inverse of its reduced inertia: ψ̈_R =
    A τ_R − B τ_L, ψ̈_L = A τ_L − B τ_R ((5.4.9), ψ̈_L as corrected in ERRATA item 1). A test
    holds the kernel's torques and rates to the generic engine's at random states."""
    if isinstance(vehicle, RollingDisk):
        rho = vehicle.rho
        P_v, P_w, c_G, c_T = (0.0, rho), (1.0, 0.0), (0.0, -rho), (1.0, 0.0)
        M = (1.0 / vehicle.J_spin, 0.0, 0.0, 1.0 / vehicle.rolling_inertia())
        return np.array([*P_v, *P_w, *c_G, *c_T, *M])
    if isinstance(vehicle, TwoWheeledRobot):
        m, rho, Ib, J, d = vehicle.m, vehicle.rho, vehicle.I_body, vehicle.J_roll, vehicle.d
        k = rho / d
        den = 2 * (m * rho**2 + 2 * J) * (2 * Ib * rho**2 + J * d**2)
        A = (4 * J * d**2 + rho**2 * (m * d**2 + 4 * Ib)) / den
        B = rho**2 * (m * d**2 - 4 * Ib) / den
        return np.array([0.5 * rho, 0.5 * rho, k, -k, -0.5 * rho, -0.5 * rho, k, -k, A, -B, -B, A])
    return None


def law_row(phase, switch: tuple[float, ...], curves: Curves) -> NDArray | None:
    """One phase's law as :data:`LAW` numbers: K*, a, norm saturation, fade², heading kind
    (0: (6.4.2), 1: a heading potential, 2: the path heading law), K_θ, θ_f; its switch (kind
    and parameters) from 8; the path heading law's curve, b, k_n and a from 16."""
    g, h = phase.gains, phase.heading
    out = np.zeros(LAW)
    out[:4] = g.K_star, g.a, 1.0 if g.saturation == "norm" else 0.0, g.fade * g.fade
    if isinstance(h, HeadingPotential):
        out[4:7] = 1.0, h.K_theta, h.theta_f
    elif isinstance(h, PathHeading):  # its frame is a curve's frame_at
        k = curves.index(getattr(h.frame, "__self__", None))
        if k is None:
            return None
        out[4:6] = 2.0, h.K_theta
        out[16:20] = k, h.b, h.k_n, h.a
    elif h is not None:
        return None
    out[8 : 8 + len(switch)] = switch
    return out


def switch_row(strategy, k: int) -> tuple[float, ...] | None:
    """The switch that ends phase ``k`` of ``strategy`` as numbers, () for none, None if it is
    one the engine does not write."""
    if strategy.switch_function(k) is None:
        return (NO_SWITCH,)
    if isinstance(strategy, OrientSettle) and k == 0:
        t = strategy.theta_f
        return (ALIGNED, math.cos(t), math.sin(t), math.cos(strategy.epsilon))
    if isinstance(strategy, Park) and k in (0, 1):
        t = strategy.theta_f
        if k == 0:
            return (
                ON_LINE_STOPPED,
                strategy.x_f,
                strategy.y_f,
                math.cos(t),
                math.sin(t),
                strategy.tol_n,
                strategy.tol_v,
            )
        return (ALIGNED_STILL, t, strategy.tol_theta, strategy.tol_omega)
    return None


class Law:
    """A strategy on a vehicle as the engine's tables: phases' terms, laws and the vehicle.

    A fleet's law holds each member's strategy: member i's phases are ``first[i]`` to
    ``last[i]`` (one member: all of them)."""

    def __init__(
        self,
        vehicle_row: NDArray,
        tables: list[NDArray],
        laws: list[NDArray],
        curves: Curves | None = None,
        members: list[int] | None = None,
        moving: Moving | None = None,
    ):
        curves = curves or Curves()
        self.curves, self.flat = curves.tables()
        """The curves' headers and numbers (:meth:`Curves.tables`)."""
        self.curve_objects = tuple(curves.found)
        """The curves themselves, in the tables' order."""
        counts = np.array(members or [len(laws)], dtype=np.int64)
        self.first = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
        self.last = (self.first + counts - 1).astype(np.int64)
        """Each member's first and last phase (rows of :attr:`laws`)."""
        self.vehicle = np.ascontiguousarray(vehicle_row)
        self.start = np.cumsum([0] + [len(t) for t in tables]).astype(np.int64)
        """Phase p's terms are rows start[p] to start[p + 1] of :attr:`terms`."""
        self.terms = np.ascontiguousarray(
            np.concatenate(tables) if sum(len(t) for t in tables) else np.zeros((0, WIDTH))
        )
        self.laws = np.ascontiguousarray(np.array(laws))
        self.phases = len(laws)
        rows = np.flatnonzero(self.terms[:, 0] == MOVING).astype(np.int64)
        self.moving = np.stack([rows, np.array(moving.source if moving else [], np.int64)])
        """(2, K): the terms' rows of moving barriers, and each one's source (see
        :class:`Moving`): the fleet's kernel sets their centres before each step."""
        kinds = self.terms[:, 0]
        self.blockable = np.array(
            [
                not np.isin(kinds[self.start[p] : self.start[p + 1]], LANE_ONLY).any()
                for p in range(self.phases)
            ]
        )
        """By phase: a block of vehicles can step it together (no moving barrier: the fleet's
        phases go lane by lane)."""

    @property
    def arrays(self) -> tuple[NDArray, NDArray, NDArray, NDArray, NDArray, NDArray]:
        """The tables as the kernels take them: vehicle, terms, start, laws, curves, flat."""
        return self.vehicle, self.terms, self.start, self.laws, self.curves, self.flat

    def warm_starts(self, n: int) -> NDArray:
        """(n, curves, WARM) warm starts (see :data:`WARM`), none yet (r = −1)."""
        out = np.zeros((n, len(self.curves), WARM))
        out[..., 3] = -1.0
        return out


def law_for(vehicle, strategy) -> Law | None:
    """The engine's tables for ``vehicle`` under ``strategy``, or None where it writes some part
    of them not (another switch, another vehicle; moving barriers: see :func:`fleet_law`)."""
    return fleet_law(vehicle, [strategy], {})


def fleet_law(vehicle, strategies, sources: dict[int, list[int]]) -> Law | None:
    """One law for a fleet of ``vehicle`` s, member i under ``strategies[i]``; their moving
    barriers' centres come from ``sources`` (see :class:`Moving`). None as :func:`law_for`."""
    row = vehicle_row(vehicle)
    if row is None:
        return None
    tables, laws, curves, moving, members = [], [], Curves(), Moving(sources), []
    for strategy in strategies:
        if not isinstance(strategy, Descent | OrientSettle | Park):
            return None
        for k, phase in enumerate(strategy.phases):
            table = term_table(phase.surface, curves, moving)
            switch = switch_row(strategy, k)
            law = law_row(phase, switch, curves) if switch is not None else None
            if table is None or law is None:
                return None
            tables.append(table)
            laws.append(law)
        members.append(len(strategy.phases))
    return Law(row, tables, laws, curves, members, moving)


def pack(vehicle, y: NDArray) -> NDArray:
    """Engine states (ROWS, N) from the live loop's (N, 2n) states (q, q̇)."""
    y = np.atleast_2d(np.asarray(y, dtype=float))
    out = np.zeros((ROWS, y.shape[0]))
    out[X], out[Y], out[TH] = y[:, 0], y[:, 1], y[:, 2]
    if isinstance(vehicle, RollingDisk):  # q = (x, y, θ, φ), q̇ = (ẋ, ẏ, θ̇, φ̇)
        out[A1], out[A2], out[U1], out[U2] = y[:, 2], y[:, 3], y[:, 6], y[:, 7]
    else:  # q = (x, y, θ, ψ_R, ψ_L), q̇ = (ẋ, ẏ, θ̇, ψ̇_R, ψ̇_L)
        out[A1], out[A2], out[U1], out[U2] = y[:, 3], y[:, 4], y[:, 8], y[:, 9]
    out[S], out[C] = sincos_array(y[:, 2])  # as the kernel takes them
    return out


def column(disk: bool, y: list[float]) -> list[float]:
    """One vehicle's engine state (the :data:`ROWS` rows) from its state y = (q, q̇) as a list:
    :func:`pack` for one, with no arrays between."""
    th = y[2]
    s, c = sincos(th)
    if disk:  # b = (x, y, θ, θ, φ, θ̇, φ̇, cos θ, sin θ)
        return [y[0], y[1], th, th, y[3], y[6], y[7], c, s]
    return [y[0], y[1], th, y[3], y[4], y[8], y[9], c, s]  # (x, y, θ, ψ_R, ψ_L, ψ̇_R, ψ̇_L, ..)


def unpack(vehicle, b: NDArray, row: NDArray) -> NDArray:
    """The live loop's (N, 2n) states from engine states; ẋ, ẏ, θ̇ from u (they lie on D)."""
    v = row[0] * b[U1] + row[1] * b[U2]
    w = row[2] * b[U1] + row[3] * b[U2]
    if isinstance(vehicle, RollingDisk):
        cols = [b[X], b[Y], b[TH], b[A2], v * b[C], v * b[S], w, b[U2]]
    else:
        cols = [b[X], b[Y], b[TH], b[A1], b[A2], v * b[C], v * b[S], w, b[U1], b[U2]]
    return np.stack(cols, axis=1)


def translational_mass(vehicle) -> float:
    """m_v with v̇ = −(G + c v)/m_v for both vehicles (G = ∇V*·heading): W = V* + ½ m_v v²
    never increases along the closed loop, whatever τ* does (it cancels in v̇)."""
    row = vehicle_row(vehicle)
    assert row is not None
    # v̇ = P_v·M (c_G G + ...): the G coefficient is −1/m_v
    coefficient = row[0] * (row[8] * row[4] + row[9] * row[5]) + row[1] * (
        row[10] * row[4] + row[11] * row[5]
    )
    return -1.0 / coefficient
