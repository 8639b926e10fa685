"""The live state's running floor: playing and pausing, stepping, the end, the timeline, the
basin job, going to a bookmark, and the snapshot viewers draw (:class:`RunState`); the core below
it is :mod:`app.live.state_core`, the edits above it :mod:`app.live.state`."""

from __future__ import annotations

import math
from dataclasses import replace

from app.experiments.basins import BasinMap
from app.experiments.targets import BasinError
from app.live.jobs import BasinJob
from app.live.simulation import Moment
from app.live.snapshot import Snapshot
from app.live.state_core import EditError, StateCore, check
from app.scenario import edits, guide
from app.scenario.fields import (
    FieldError,
)
from app.scenario.model import (
    Bookmark,
)


class RunState(StateCore):
    """The state while it runs: the clock, the timeline, the jobs, the snapshot."""

    # -- basins of attraction ----------------------------------------------------------------
    def start_basins(self, n: int, t_end: float) -> None:
        """Compute the basin map of the scenario as it is now, in a background process."""
        n = int(check("run", "basin_grid", n, "basin grid"))
        t_end = check("run", "basin_t_end", t_end, "basin duration")
        with self.lock:
            if self.live_basins.on:
                raise EditError("the live basin map is on: it maps every edit already")
            if self.basins_running:
                raise EditError("a basin map is already being computed: wait or cancel it")
            g, edit = self.display.grid, self.edit_version
            span = (g.x_min, g.x_max, g.y_min, g.y_max)

            def progress(f: float) -> None:
                self.basin_status = f"basin map: {100 * f:.0f} % of {t_end:g} s simulated"

            def done(result: BasinMap | None, error: str | None) -> None:
                with self.lock:
                    if result is None:
                        self.basin_status = f"basin map failed: {error}"
                        return
                    self.surface_version += 1  # first: who sees the map sees it drawn
                    self.basin_status = result.summary()
                    self.basin, self.basin_edit = result, edit

            try:
                self.basin_job = BasinJob(self.scenario, n, t_end, span, progress, done)
            except BasinError as exc:
                raise EditError(str(exc)) from None
            self.basin_status = f"basin map: {n} x {n} starts, starting"

    @property
    def basins_running(self) -> bool:
        """A basin map is being computed (its Compute button waits, its Cancel can act)."""
        job = self.basin_job
        return job is not None and job.running

    def cancel_basins(self) -> None:
        """Stop the map under way (and the live map, if it is on)."""
        self.live_basins.set(False)
        job = self.basin_job
        if job is not None and job.running:
            job.cancel()
            self.basin_status = "basin map cancelled"

    # -- the timeline ----------------------------------------------------------------------------
    def scrub(self, t) -> None:
        """Pause and show the run as it was at time ``t`` (the last recorded row at or before)."""
        t = check("run", "timeline", t)
        with self.lock:
            if not self.sim.run_record.count:
                raise EditError("timeline: nothing recorded yet")
            m = self.sim.moment(t)
            self.playing = self.waiting = False
            self._scrub = (m.t, self.sim.generation)
            self.status = (
                f"looking back at t = {m.t:.2f} s (the run reached {self.recorded_until:.2f} s): "
                "'Resume from here' continues from this state on the surface as it is now; "
                "'Play' goes back to where the run was"
            )

    def resume_from_here(self) -> None:
        """Continue from the time the timeline shows (the run after it is dropped); not
        looking back, play."""
        with self.lock:
            t = self.scrubbed
            if t is None:
                self.set_playing(True)
                return
            t0 = self.sim.resume_at(t)
            self.sim.run_record.mark(t0, "resumed")
            self._scrub = None
            self.ended = False
            self._sync_display()
            self.playing = True
            self.status = f"resumed from t = {t0:.2f} s"

    # -- running -------------------------------------------------------------------------------
    def set_playing(self, playing: bool) -> None:
        """Play or pause; play after the run ended starts it again from the start; play while
        looking back goes back to where the run was."""
        with self.lock:
            if playing and self.scrubbed is not None:
                self._scrub = None
                self.status = f"back to t = {self.stepper.t:.2f} s"
            if playing and self.ended:
                self.reset()
            self.playing = bool(playing)
            self.waiting = False
            if playing:
                self.sim.reset_clock()

    def go_to_bookmark(self, k: int) -> Bookmark:
        """Run the scenario as it is from its start to bookmark ``k``'s time and pause there
        (the same state every time); returns the bookmark (the viewer puts the camera)."""
        with self.lock:
            s = self.scenario
            try:
                b = s.bookmarks[edits.bookmark_index(s, k)]
            except FieldError as exc:
                raise EditError(str(exc)) from None
            self.sim.start(s)
            self._scrub, self.ended, self.waiting, self.playing = None, False, False, False
            until = min(b.t, s.duration)

            def run() -> str | None:
                said = None
                while self.stepper.t < until - 1e-9:
                    t = self.stepper.t
                    said = self.sim.advance(1 / 30, 1.0, math.inf, until) or said
                    if self.stepper.t <= t:
                        break
                return said

            self._guarded(run)
            self._sync_display()
            self.bookmark = k
            if self._held and self._status.startswith("paused: the simulation blew up"):
                return b
            late = f" (the run ends at {s.duration:g} s)" if b.t > s.duration else ""
            self.hold(
                f"bookmark {k + 1} of {len(s.bookmarks)}, '{b.title[:60]}': t = "
                f"{self.stepper.t:.2f} s{late}; press Play to go on"
            )
            return b

    def rename(self, name: str) -> None:
        """The scenario's name (a Save as under another file name): one undoable edit."""
        with self.lock:
            if name != self.scenario.name:
                self._apply(replace(self.scenario, name=name), what=f"rename to {name!r}")

    def set_loop(self, loop: bool) -> None:
        with self.lock:
            self.loop = check("run", "loop", loop)

    def set_restart_on_edit(self, on: bool) -> None:
        with self.lock:
            self.restart_on_edit = check("run", "restart_on_edit", on)

    def wait_for_viewer(self) -> None:
        """Hold the run at t = 0 until :meth:`viewer_connected` (the first browser)."""
        with self.lock:
            self.playing, self.waiting = False, True
            self.hold("waiting for a browser: the run starts when the first one connects")

    def hold_paused(self) -> None:
        """Hold the run at t = 0 until Play is pressed (``--paused``: for a lecture, or a
        machine whose browser takes seconds to draw the first frame)."""
        with self.lock:
            self.playing, self.waiting = False, False
            self.hold(f"{self.scenario.name}: paused at t = 0; press Play to start")

    def viewer_connected(self) -> None:
        """A browser connected: the first one starts the run from t = 0."""
        with self.lock:
            if not self.waiting:
                return
            self.waiting = False
            self.sim.start(self.scenario)
            self._sync_display()
            self.playing = True
            self.status = f"{self.scenario.name}: started at t = 0 when this page connected"

    def _end(self) -> None:
        """At the duration: loop, or pause and say what happened."""
        caveat = guide.caveat(self.scenario)
        if self.loop:
            said = self.sim.end_message()
            self.sim.start(self.scenario)
            self._sync_display()
            self.status = f"looped ({said})"
            return
        self.playing, self.ended = False, True
        self.hold(self.sim.end_message(caveat))

    def set_speed(self, speed) -> None:
        with self.lock:
            self.speed = check("run", "speed", speed)
            self.sim.reset_clock()

    def step_once(self) -> None:
        """Pause and advance by one display frame's worth (1/30 s of simulated time)."""
        with self.lock:
            self.playing = False
            self._scrub = None
            self._guarded(lambda: self.sim.run_steps(max(1, round((1 / 30) / self.stepper.dt))))
            self.sim.record()

    def advance(self, wall_dt: float, budget: float = 0.02) -> None:
        """Advance by wall_dt × speed of simulated time (at most ``budget`` s of compute)."""
        with self.lock:
            if not self.playing:
                return
            until = self.scenario.duration
            speed = self.speed
            self._guarded(lambda: self.sim.advance(wall_dt, speed, budget, until))
            self.warn("spin", self.sim.check_spin())
            if self.playing and self.sim.stepper.t >= until - 1e-9:
                self._end()

    def advance_exactly(self, dt: float) -> None:
        """Advance by ``dt`` of simulated time whatever it costs (recordings: no wall clock)."""
        with self.lock:
            speed, self.speed = self.speed, 1.0
            try:
                self.advance(dt, budget=math.inf)
            finally:
                self.speed = speed

    def snapshot(self) -> Snapshot:
        with self.lock:
            sim = self.sim
            st = sim.stepper
            n = self.scenario.vehicle.n
            x, y = float(st.y[0]), float(st.y[1])
            surface = st.controller.surface
            fleet = sim.fleet
            m = self.moment()
            if m is not None:  # looking back: the recorded state, on the surface of its phase
                return self._snapshot_at(m)
            return Snapshot(
                t=st.t,
                y=st.y.copy(),
                tau=st.torques(),
                V_grad=surface.gradient_at(x, y),
                V=float(surface.value(x, y)),
                phase=st.strategy.phases[st.phase].name,
                playing=self.playing,
                status=self._status_lines(),
                trail=sim.trail.rows(),
                speed_requested=self.speed,
                speed_actual=sim.actual_speed(),
                versions=self.versions,
                others=tuple(o.y[:n].copy() for o in fleet.steppers[1:]) if fleet else (),
                movers=fleet.mover_centres() if fleet else None,
                switches=len(st.switch_points),
                ghosts=tuple(g.q.copy() for g in sim.ghosts),
                ghost_trails=tuple(g.trail.rows() for g in sim.ghosts),
                loop=fleet.loop if fleet else st.loop,
            )

    def _snapshot_at(self, m: Moment) -> Snapshot:
        sim, st = self.sim, self.stepper
        n = self.scenario.vehicle.n
        phase = st.strategy.phases[min(m.phases[0], len(st.strategy.phases) - 1)]
        x, y = float(m.ys[0][0]), float(m.ys[0][1])
        fleet = sim.fleet
        return Snapshot(
            t=m.t,
            y=m.ys[0].copy(),
            tau=m.torques.copy(),
            V_grad=phase.surface.gradient_at(x, y),
            V=float(phase.surface.value(x, y)),
            phase=phase.name,
            playing=False,
            status=self._status_lines(),
            trail=m.trail.copy(),
            speed_requested=self.speed,
            speed_actual=0.0,
            versions=self.versions,
            others=tuple(yy[:n].copy() for yy in m.ys[1:]),
            movers=fleet.mover_centres(m.t) if fleet else None,
            switches=len(st.switch_points),
            ghosts=tuple(y[: len(y) // 2].copy() for y in m.ghosts),
            ghost_trails=m.ghost_trails,
            other_trails=m.other_trails,
        )
