"""The compiled closed loop: both vehicles, every phase of a strategy, N vehicles at once.

One RK4 loop, compiled with numba, steps the closed loop of the virtual-surface controller on D
for a block of vehicles (one for the live app, thousands for a basin map), each in its own
phase of the strategy, with each phase's switch located inside the step by bisection as the
reference :class:`dynamics.simulate.Stepper` locates it.

**Both vehicles, one form.** On D each vehicle's state is (x, y, θ, a₁, a₂, u₁, u₂): the disk's
u = (θ̇, φ̇) (a₂ = φ), the robot's u = (ψ̇_R, ψ̇_L) (a = (ψ_R, ψ_L)). Its velocity along the
heading and its turn rate are linear in u, v = P_v·u and ω = P_ω·u (disk: v = ρ φ̇ (5.4.3),
ω = θ̇; robot: v = ρ(ψ̇_R + ψ̇_L)/2, ω = ρ(ψ̇_R − ψ̇_L)/d (5.2.10)); ẋ = v cos θ, ẏ = v sin θ. The
controller's two torques are linear in G = ∇V*·(cos θ, sin θ), in τ* and in u:

    τ_i = c_G,i G + c_T,i τ* − a u_i,    u̇ = M τ,

disk: τ = (τ_θ, τ_φ) with c_G = (0, −ρ), c_T = (1, 0), M = diag(1/J_spin, 1/(J_roll + mρ²))
((6.3.1)-(6.3.2) with (5.4.6)); robot: c_G = (−ρ/2, −ρ/2), c_T = (ρ/d, −ρ/d) (the matching
(6.2.7) in closed form, :func:`dynamics.loop_tables.vehicle_row`) and M the inverse of its
reduced inertia ((5.4.9) with ψ̈_L as corrected in ERRATA item 1). τ* is (6.4.2) with its
saturation and fade, a heading potential −K_θ sin(θ − θ_f) (conclusion 4), or the path heading
law of :class:`dynamics.control.PathHeading` (its sin(θ − θ_d) by the angle addition formulas).

**cos θ and sin θ** of each stage's θ are :func:`dynamics.trig.sincos`'s (fdlibm's polynomials,
within 1 ulp of libm's, which the reference evaluates: libm's calls cannot be vectorized), and
are carried beside θ in the state (the switches and the conversion to (q, q̇) read them).

**Surfaces** are tables of terms (:func:`dynamics.loop_tables.term_table`): goal bowls, line
troughs, path troughs PT-1 and PT-2, drives, Gaussian bumps (truncated as
:class:`surfaces.surface.ObstacleIndex` truncates them), keep-out barriers, and the curve
terms (a trough and an eased drive along a smooth curve), summed in the order
:class:`surfaces.surface.Surface` sums them. A curve's closest point is found as
:class:`surfaces.curve.Curve` finds it for one point: Newton from the vehicle's last answer
where a bound certifies that it gives the global search's answer, else from the nearest dense
sample (:mod:`dynamics.kernels.closest`); each vehicle keeps its own warm starts. The path
heading law reads the same closest point. Moving barriers (the other vehicles of a fleet, the
movers) are rows whose centres :func:`dynamics.kernels.stepping.fleet` sets before each step
(:func:`dynamics.loop_tables.fleet_law`).

The kernels are plain Python in :mod:`dynamics.kernels` (the closest point, ∇V*, the loop
vehicle by vehicle, the loop by blocks), compiled together by :func:`prepare`; this module
makes them ready and steps vehicles with them (:class:`Engine`); the tables they read are
:mod:`dynamics.loop_tables`. The file is long because the engine's bookkeeping (blocks by
phase, threads, the switches that hold at the start, states in and out) sits with the calls.
"""

from __future__ import annotations

import hashlib
import itertools
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dynamics import cores, loop_tables, trig
from dynamics.kernels import blocked, closest, slope, stepping
from dynamics.loop_tables import (
    LAW,
    U1,
    U2,
    WIDTH,
    Law,
    X,
    Y,
    column,
    pack,
    unpack,
    vehicle_row,
)
from dynamics.loop_tables import law_for as law_for
from dynamics.loop_tables import translational_mass as translational_mass
from dynamics.vehicles import RollingDisk

MAX_ABS = 1e8
"""|state| beyond which a vehicle has blown up (as :data:`dynamics.integrate.MAX_ABS`)."""

BLOCK = closest.LANES
"""Vehicles a thread steps together: each operation runs over a block in a row, which the
compiler turns into vector instructions."""

REGROUP = 50
"""Steps after which a long call forms its blocks again by phase (vehicles that switched)."""


# -- the kernel (compiled by :func:`_build`) --------------------------------------------------


_compiled: dict[str, Any] = {}
KERNEL_MODULES = (closest, slope, stepping, blocked)
"""The kernels' modules, in plain Python until :func:`_build` compiles them."""
compile_seconds: float | None = None
"""How long the kernels took to compile or load from numba's cache (None: not yet)."""
_preparing: dict[str, Any] = {}


JIT: dict[str, Any] = {"cache": True, "error_model": "numpy"}
"""numba's options for every kernel (besides ``inline="always"`` or ``nogil``, as ``KERNELS``
says): part of :func:`cache_key`, as numba's own check of a cached function does not see them."""


def cache_key(sources: list[Path], numba_version: str, options: str = "") -> str:
    """A name for the kernels' machine code: a hash of every source file they are compiled
    from, of numba's version and of the options they are compiled with. (numba checks a cached
    function against its own file only: a change in a function it inlines or calls from
    another file, or in the options, would load stale code.)"""
    h = hashlib.sha256(f"{numba_version} {options}".encode())
    for path in sources:
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return "loop-" + h.hexdigest()[:16]


def cache_dir() -> Path:
    """Where numba keeps the kernels' machine code: a directory named by :func:`cache_key`,
    beside the kernels' sources where that can be written (as numba's own cache), else in
    the user's cache. Another source, another directory: nothing stale is ever loaded."""
    import numba

    modules = (*KERNEL_MODULES, trig, loop_tables)
    sources = [Path(str(m.__file__)) for m in modules]
    key = cache_key(sources, str(numba.__version__), repr(sorted(JIT.items())))
    base = Path(str(closest.__file__)).parent / "__pycache__"
    try:
        base.mkdir(exist_ok=True)
        if os.access(base, os.W_OK):
            return base / key
    except OSError:
        pass
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "virtual-surfaces" / key


def _forget_other_builds(here: Path) -> None:
    """Remove the machine code of other sources beside ``here`` (and numba's own in-tree cache
    of the kernels, from before the directories had names)."""
    for old in here.parent.glob("loop-*"):
        if old != here and old.is_dir():
            shutil.rmtree(old, ignore_errors=True)
    for old in [*here.parent.glob("*.nbi"), *here.parent.glob("*.nbc")]:
        old.unlink(missing_ok=True)


def _build() -> tuple[Any, Any]:
    """Compile the kernels once per process (numba caches the machine code on disk: another
    process loads it); the time goes to :data:`compile_seconds`."""
    global compile_seconds
    if "advance" in _compiled:
        return _compiled["advance"], _compiled["torques"]
    with _building:  # (the app's background start and a command's own, one at a time)
        if "advance" in _compiled:
            return _compiled["advance"], _compiled["torques"]
        t0 = time.perf_counter()
        here = _decorate()
        _warm()
        _forget_other_builds(here)
        compile_seconds = time.perf_counter() - t0
        _compiled["advance"], _compiled["torques"] = stepping.advance, stepping.torques_now
        _compiled["fleet"] = stepping.fleet
        _compiled["block"] = blocked._block
        _compiled["distances"] = closest.distances
        return _compiled["advance"], _compiled["torques"]


_building = threading.RLock()


def _decorate() -> Path:
    """Make each kernel module's functions numba's, as its ``KERNELS`` says (inlined into
    their callers, or a kernel of their own: the lanes' and blocks' loops run in threads
    without the GIL), caching their machine code in :func:`cache_dir` (returned)."""
    import numba

    here = cache_dir()
    if "decorated" in _preparing:
        return here
    saved = numba.config.CACHE_DIR  # type: ignore[attr-defined]
    numba.config.CACHE_DIR = str(here)  # type: ignore[attr-defined]  # (read as each is made)
    try:
        for module in KERNEL_MODULES:
            for name, kind in module.KERNELS.items():
                f = getattr(module, name)
                if kind == "inline":
                    f = numba.njit(**JIT, inline="always")(f)
                else:
                    f = numba.njit(**JIT, nogil=kind == "nogil")(f)
                setattr(module, name, f)
    finally:
        numba.config.CACHE_DIR = saved  # type: ignore[attr-defined]
    _preparing["decorated"] = True
    return here


PARTS = ("lanes", "blocks")
"""The kernels in two halves that share little (the lane kernels with the fleet's and the
torques'; the blocks'): a first start compiles them at once, a child process a core
(:func:`build_part`), and loads them both from numba's cache."""


def build_part(part: str) -> None:
    """Compile one of :data:`PARTS` (or ``"all"``, one kernel after the other) into numba's
    cache (a child process's work)."""
    _decorate()
    _warm(part)


def _compile_apart() -> list[int | None]:
    """A first compile on two cores or more: :data:`PARTS` at once in child processes, which
    write numba's on-disk cache without holding this process's GIL; returns their exit codes.
    (What a child leaves undone, :func:`_build` compiles here after.)"""
    parts = PARTS if cores.count() >= 2 else ("all",)
    env = dict(os.environ)  # the children import these sources, wherever they are
    root = str(Path(__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    code = "from dynamics import compiled; compiled.build_part({!r})"
    children = []
    try:
        for part in parts:
            cmd = [sys.executable, "-c", code.format(part)]
            out = subprocess.DEVNULL
            children.append(subprocess.Popen(cmd, env=env, stdout=out, stderr=out))
    except OSError:
        pass  # then it is compiled here
    for child in children:
        try:
            child.wait(timeout=600)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
    return [child.returncode for child in children]


PARALLEL_FROM = 64
"""Vehicles from which a call spreads them over the cores, in threads (fewer: this thread)."""


def _warm(part: str = "all") -> None:
    """Call every kernel (of ``part``: one of :data:`PARTS`, or all) once on one vehicle:
    numba compiles them (or loads them from its cache) for the types every later call has."""
    disk = RollingDisk()
    terms = np.zeros((1, WIDTH))  # a goal bowl at the origin
    terms[0, 3] = 1.0
    row = vehicle_row(disk)
    assert row is not None
    law = Law(row, [terms], [np.zeros(LAW)])
    b = pack(disk, np.zeros((1, 8)))
    one = np.zeros(1, dtype=np.int64)
    phase, status, sw, warm = one.copy(), one.copy(), np.zeros((1, 1, 3)), law.warm_starts(1)
    skip = np.zeros(1, dtype=np.int64)
    if part != "blocks":
        stepping.advance(*law.arrays, warm, law.last, b, phase, status, 0.0, 0.01, 1, sw, skip, one)
        stepping.torques_now(*law.arrays, warm, b, phase, one, np.empty((2, 1)))
        stepping.rates_now(*law.arrays, warm[0], 0, b[:, 0].copy(), np.empty(5))
        centres, radii, near = np.zeros((2, 0, 2)), np.zeros(0), np.zeros(2)
        mv = (law.last, law.moving, centres, radii, b, phase, status)
        stepping.fleet(*law.arrays, warm, *mv, 0.0, 0.01, 1, sw, near)
    if part != "lanes":
        order = np.zeros(1, dtype=np.int64)
        blocked._block(*law.arrays, warm, law.last, b, phase, 0.01, 1, order, 0, 1, skip)


def rates(law: Law, phase: int, z: NDArray) -> NDArray:
    """The compiled (ẋ, ẏ, θ̇, u̇₁, u̇₂) of one engine state ``z`` (:data:`ROWS` numbers) under
    ``phase`` of ``law`` (for tests against the generic engine)."""
    _build()
    out = np.empty(5)
    z = np.ascontiguousarray(z, dtype=float)
    stepping.rates_now(*law.arrays, law.warm_starts(1)[0], int(phase), z, out)
    return out


COMPILING = "compiling the closed loop (once: later runs load it from the cache)..."


def ready() -> bool:
    """Whether the kernels are compiled (or loaded) in this process."""
    return "advance" in _compiled


def prepare(background: bool = False, say=None) -> bool:
    """Make the kernels ready; True once they are.

    A first compile runs in child processes, the two :data:`PARTS` at once on two cores or
    more (:func:`_compile_apart`), which write numba's on-disk cache; this process then loads
    the kernels from it (about a second, as every later start does).
    ``background=False``: now (a command line; ``say(line)`` is called once if it takes over
    a second, which is a first compile). ``background=True``: return at once (False until
    ready) and do it in a thread; the live app serves meanwhile on the reference path
    (:class:`dynamics.simulate.Stepper` takes the compiled loop only once :func:`ready`).
    """
    if ready():
        return True
    if not background:
        timer = None
        if say is not None:
            timer = threading.Timer(1.0, say, (COMPILING,))
            timer.daemon = True
            timer.start()
        try:
            _compile_first()
            _build()
        finally:
            if timer is not None:
                timer.cancel()
        return True
    if "thread" not in _preparing:
        thread = threading.Thread(target=_prepare_in_child, name="compile-loop", daemon=True)
        _preparing["thread"] = thread
        thread.start()
    return False


def cached() -> bool:
    """Whether numba's on-disk cache holds the kernels of these sources (:func:`cache_dir`):
    then loading them takes about a second and needs no child process."""
    here = cache_dir()
    entries = ("stepping.advance-*.nbi", "blocked._block-*.nbi")
    return all(any(here.rglob(entry)) for entry in entries)


def _compile_first() -> None:
    """:func:`_compile_apart` unless the cache holds the kernels; under :func:`_build`'s lock
    (the app's background start and a command's own wait for the same children)."""
    with _building:
        if not cached():
            _compile_apart()


def _prepare_in_child() -> None:
    _compile_first()
    _prepare_here()


def _prepare_here() -> None:
    try:
        _build()
    except Exception as exc:
        _preparing["error"] = f"{type(exc).__name__}: {exc}"


class Engine:
    """N vehicles of one kind under one strategy, stepped by the compiled loop.

    The live app, ghosts and fleets use it with N = 1; basin maps, sweeps and studies with
    thousands. Its numbers are the reference's (:class:`dynamics.simulate.Stepper` on the
    generic engine) to rounding over a step; a test holds whole runs to 1e-9.
    """

    def __init__(self, vehicle, law: Law, y0: NDArray, dt: float, t0: float = 0.0):
        _build()
        self.vehicle, self.law, self.dt = vehicle, law, float(dt)
        self.disk = isinstance(vehicle, RollingDisk)
        self._row = law.vehicle.tolist()
        self.b = pack(vehicle, y0)
        self.n = self.b.shape[1]
        self.t0 = self.t = float(t0)
        self.steps = 0
        self.first = np.broadcast_to(law.first, (self.n,)).copy()
        self.last = np.broadcast_to(law.last, (self.n,)).copy()
        """Each vehicle's first and last phase (a fleet's law holds every member's)."""
        self.phase = self.first.copy()
        self.status = np.zeros(self.n, dtype=np.int64)
        """0 while a vehicle runs; else the step (from 1) at which it would have blown up."""
        self.skip = np.zeros(self.n, dtype=np.int64)
        """The steps of this call a vehicle took in its block before it left it (0: none, or
        it did not leave): it takes the rest lane by lane."""
        self.switch_t = np.full((self.n, law.phases, 3), np.nan)
        """switch_t[i, p]: (t, x, y) where vehicle i entered phase p (NaN: not yet)."""
        self.warm = law.warm_starts(self.n)
        """Each vehicle's warm start on each curve (see :func:`_closest`)."""
        self._all = np.arange(self.n, dtype=np.int64)
        self._tables = (*law.arrays, self.warm, self.last, self.b, self.phase, self.status)
        """The lane kernel's first arguments (each array changed in place, never replaced)."""
        self.check_switches()

    def load(self, y: NDArray, t: float, phase: int) -> None:
        """One vehicle's state, time and phase, to go on from (the live loop's Stepper)."""
        self.b[:, 0] = column(self.disk, y.tolist())
        self.t0 = self.t = float(t)
        self.steps = 0
        self.phase[:] = self.first + phase
        self.status[:] = 0
        self.switch_t[:] = np.nan
        self.warm[...] = self.law.warm_starts(1)

    def speed(self, lanes: NDArray | None = None) -> NDArray:
        """v, each vehicle's velocity along its heading."""
        u = self._rates_u(lanes)
        return self.law.vehicle[0] * u[0] + self.law.vehicle[1] * u[1]

    def turn_rate(self, lanes: NDArray | None = None) -> NDArray:
        """ω = θ̇."""
        u = self._rates_u(lanes)
        return self.law.vehicle[2] * u[0] + self.law.vehicle[3] * u[1]

    def curve_points(self, curve, lanes: NDArray) -> tuple[NDArray, NDArray] | None:
        """Each vehicle's last closest point on ``curve`` (its warm start's, a point on the
        curve: NaN where it has none yet), or None if the loop does not use the curve."""
        k = next((k for k, c in enumerate(self.law.curve_objects) if c is curve), None)
        if k is None:
            return None
        # (in closest.WARM's order: r at 3, r < 0 before the first answer; the curve at u at 5, 6)
        none = self.warm[lanes, k, 3] < 0.0
        return (
            np.where(none, np.nan, self.warm[lanes, k, 5]),
            np.where(none, np.nan, self.warm[lanes, k, 6]),
        )

    def _rates_u(self, lanes: NDArray | None) -> NDArray:
        """The rows u₁, u₂ of the vehicles ``lanes`` (only those two gathered; ``take``: a
        fancy index on the second axis costs ~5x as much)."""
        u = self.b[U1 : U2 + 1]
        return u if lanes is None else np.take(u, lanes, axis=1)

    def check_switches(self) -> None:
        """Enter the next phase where a switch already holds (at the start, as the reference)."""
        self.advance(0)

    def advance(self, count: int, lanes: NDArray | None = None) -> None:
        """``count`` steps of the vehicles ``lanes`` (all by default)."""
        idx = self._all if lanes is None else np.asarray(lanes, dtype=np.int64)
        L = self.law
        if count == 0:  # only the switches that hold now
            self._settle(idx)
            return
        blocks = idx.size >= PARALLEL_FROM and L.blockable.any()
        # a vehicle whose switch fires leaves its block until the end of the call: in long
        # calls the blocks are formed again every REGROUP steps
        part = REGROUP if blocks and L.phases > 1 else count
        for done in range(0, count, part):
            k = min(part, count - done)
            rest = self._advance_blocks(idx, k) if blocks else idx
            if rest.size:
                args = (*self._tables, float(self.t), self.dt, int(k), self.switch_t, self.skip)
                _spread(_compiled["advance"], args, rest)
                if blocks:  # (only a block sets a vehicle's skip)
                    self.skip[rest] = 0
            self.steps += k
            self.t = self.t0 + self.steps * self.dt

    def _advance_blocks(self, idx: NDArray, count: int) -> NDArray:
        """Step the vehicles of ``idx`` in a phase a block can step, in blocks of up to
        :data:`BLOCK` of one phase (:func:`_block`); returns the others (and those stopped)
        and those that left their block during the call (from the step in :attr:`skip`)."""
        idx = idx[self.status[idx] == 0]
        ph = self.phase[idx]
        ok = self.law.blockable[ph]
        lanes, ph = idx[ok], ph[ok]
        if lanes.size:
            if ph.size > 1 and np.any(ph != ph[0]):
                by = np.argsort(ph, kind="stable")
                lanes, ph = lanes[by], ph[by]
            groups = np.concatenate([[0], np.flatnonzero(np.diff(ph)) + 1, [ph.size]])
            order = np.ascontiguousarray(lanes)
            state = (self.warm, self.last, self.b, self.phase)
            args = (*self.law.arrays, *state, float(self.dt), int(count), order)
            n_cores = cores.count()
            spans = [s for a, e in itertools.pairwise(groups) for s in _blocks(a, e, n_cores)]
            self.skip[lanes] = -1  # (a vehicle that leaves its block: the step it left at)
            run = _compiled["block"]
            cores.each_next(lambda span: run(*args, span[0], span[1], self.skip), spans, n_cores)
            gone = self.skip[lanes] >= 0
            self.skip[lanes[~gone]] = 0
            if gone.any():
                return np.concatenate([idx[~ok], lanes[gone]])
        return idx[~ok]

    def _settle(self, idx: NDArray) -> None:
        for i in idx:
            while self.phase[i] < self.last[i]:
                g = switch_at(self.law, int(self.phase[i]), self.b[:, i])
                if g <= 0.0:
                    break
                self.phase[i] += 1
                self.switch_t[i, self.phase[i]] = (self.t, self.b[X, i], self.b[Y, i])

    def advance_fleet(self, count: int, centres: NDArray, radii: NDArray, near: NDArray) -> int:
        """``count`` steps of the vehicles as one fleet (:func:`_fleet`): the movers at
        ``centres`` (count + 1, M, 2) by step, of keep-out ``radii``; ``near`` is updated.
        Returns the steps taken (fewer: a vehicle would have blown up, its status says)."""
        L = self.law
        done = _compiled["fleet"](
            *L.arrays,
            self.warm,
            self.last,
            L.moving,
            np.ascontiguousarray(centres, dtype=float),
            np.ascontiguousarray(radii, dtype=float),
            self.b,
            self.phase,
            self.status,
            float(self.t),
            float(self.dt),
            int(count),
            self.switch_t,
            near,
        )
        self.steps += done
        self.t = self.t0 + self.steps * self.dt
        return int(done)

    def torques(self, lanes: NDArray | None = None) -> NDArray:
        """(N, 2): each vehicle's two torques now (disk (τ_θ, τ_φ), robot (τ_R, τ_L))."""
        idx = self._all if lanes is None else np.asarray(lanes, dtype=np.int64)
        out = np.empty((2, idx.size))
        torques_into(self.law, self.warm, self.b, self.phase, idx, out)
        return out.T

    @property
    def y(self) -> NDArray:
        """(N, 2n): the states in the live loop's coordinates (q, q̇)."""
        return unpack(self.vehicle, self.b, self.law.vehicle)

    def y1(self) -> NDArray:
        """The first vehicle's state (2n,), as :attr:`y` [0] (cheaper: no arrays between)."""
        x, y, th, a1, a2, u1, u2, c, s = self.b[:, 0].tolist()
        r = self._row
        v, w = r[0] * u1 + r[1] * u2, r[2] * u1 + r[3] * u2
        if self.disk:
            return np.array([x, y, th, a2, v * c, v * s, w, u2])
        return np.array([x, y, th, a1, a2, v * c, v * s, w, u1, u2])


def torques_into(
    law: Law, warm: NDArray, b: NDArray, phase: NDArray, lanes: NDArray, out: NDArray
) -> None:
    """The torques now of the vehicles ``lanes`` of the engine states ``b`` (each in its row of
    ``phase``, its closest points from ``warm``, which it updates) into ``out`` (2, lanes)."""
    _compiled["torques"](*law.arrays, warm, b, phase, lanes, out)


def _spread(kernel, args: tuple, lanes: NDArray) -> None:
    """``kernel(*args, lanes)``, the lanes cut into a share per core run in threads (the kernel
    holds no GIL) from :data:`PARALLEL_FROM` vehicles."""
    if lanes.size < PARALLEL_FROM or (n_cores := cores.count()) == 1:
        kernel(*args, lanes)
        return
    shares = [np.ascontiguousarray(a) for a in np.array_split(lanes, n_cores)]
    cores.each_next(lambda share: kernel(*args, share), shares, n_cores)


def _blocks(a: int, e: int, n_cores: int) -> list[tuple[int, int]]:
    """The vehicles ``order[a:e]`` (of one phase) in blocks of up to :data:`BLOCK`, of equal
    sizes, as many as a multiple of ``n_cores`` where each holds PARALLEL_FROM / 2 or more."""
    n = e - a
    k = -(-n // BLOCK)
    if n_cores > 1 and n >= n_cores * (PARALLEL_FROM // 2):
        k = -(-k // n_cores) * n_cores
    cuts = [a + (j * n) // k for j in range(k + 1)]
    return list(itertools.pairwise(cuts))


def switch_at(law: Law, p: int, z: NDArray) -> float:
    """g of phase p's switch (row p of the law) at the engine state z (:data:`ROWS`,): the
    kernel's own, for the few checks outside it (−1 where the phase has none)."""
    _build()
    return float(stepping.switch(law.vehicle, law.laws, p, np.ascontiguousarray(z)))


class CurveDistance:
    """The distance from each of n points to a curve (:class:`surfaces.curve.Curve`), point j's
    closest point found from its last one, as the loop finds a vehicle's (:func:`_closest`):
    a basin map's measure against a path, at the cost of a few Newton steps a point."""

    def __init__(self, curve, n: int):
        _build()
        header, self.flat = curve.kernel_tables()
        self.header = np.ascontiguousarray(header[None, :])
        self.warm = np.zeros((n, 1, closest.WARM))
        self.warm[..., 3] = -1.0  # no answer yet: the first search is global

    def __call__(self, x: NDArray, y: NDArray, lanes: NDArray) -> NDArray:
        """Distances of the points (x[j], y[j]), point j being number ``lanes[j]``."""
        out = np.empty(len(lanes))
        x, y = np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(y, dtype=float)
        lanes = np.ascontiguousarray(lanes, dtype=np.int64)
        _compiled["distances"](self.header, self.flat, self.warm, lanes, x, y, out)
        return out


def available() -> bool:
    """numba is a core dependency; this says whether it imports here."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True
