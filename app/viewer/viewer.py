"""The viser front end: builds the panels and the scene, and draws one snapshot per frame.

Callbacks only ask :class:`app.live.state.AppState` for changes (which validates them under its
lock); :meth:`Viewer.render` reads a snapshot of the state and brings the scene and the GUI up
to date, redrawing only what the state's version counters say changed. :meth:`Viewer.run` is
the loop: advance the simulation, render, sleep to the frame period.

It is long because it is where every part of the screen meets: it builds each panel and the
scene, and each frame it decides which of them to bring up to date (each part's drawing is in
its own module).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import viser
from numpy.typing import NDArray

from app.live.simulation import wrapped
from app.live.snapshot import Marks, MeshSource, RingBuffer, Snapshot, Versions
from app.live.state import AppState
from app.paths import scenarios_folder
from app.text import plain
from app.viewer.binding import Binding
from app.viewer.camera import TOP, fit_view
from app.viewer.clicks import Clicks
from app.viewer.fleet import FleetView, colour_of
from app.viewer.ghosts import GhostView
from app.viewer.markers import Markers
from app.viewer.panels.basins import BasinsPanel
from app.viewer.panels.files import FilesPanel
from app.viewer.panels.guide import GuidePanel
from app.viewer.panels.obstacles import ObstaclesPanel
from app.viewer.panels.plots import PlotsPanel
from app.viewer.panels.run import RunPanel
from app.viewer.panels.study import StudyPanel
from app.viewer.panels.surface import SurfacePanel
from app.viewer.panels.vehicle import VehiclePanel
from app.viewer.presenter import Presenter, legend_tags
from app.viewer.surface_mesh import SurfaceMesh
from app.viewer.vehicle_model import Overlays, vehicle_model

log = logging.getLogger(__name__)

TRAIL_COLOUR = np.array([230, 80, 30])
ELEVATIONS = tuple(math.radians(e) for e in (55.0, 65.0, 75.0, 85.0))
"""The 3D view looks down at the first of these from which the surface hides neither the
vehicle, its start, its goal nor much of its paths (a trough's walls, keep-out pillars),
from the south."""


def canvas_known(cam) -> bool:
    """Whether a browser's camera report describes a canvas a view can be fitted to: finite,
    a width and a height of at least a pixel, a field of view in (0, π), and an aspect within
    (1/20, 20). Anything else (a report with ``image_height = 0``, say) is a client's word
    that cannot be drawn to: that browser is fitted as one of the default size."""
    try:  # (viser's aspect is width / height: read only once the height is known)
        w, h, fov = (float(v) for v in (cam.image_width, cam.image_height, cam.fov))
        if not (all(math.isfinite(v) for v in (w, h, fov)) and w >= 1 and h >= 1):
            return False
        aspect = float(cam.aspect)
    except (TypeError, ValueError, ArithmeticError):
        return False
    return 0 < fov < math.pi and math.isfinite(aspect) and 0.05 < aspect < 20


class Viewer:
    """Binds one :class:`AppState` to one viser server (shared by every browser)."""

    def __init__(
        self,
        server: viser.ViserServer,
        state: AppState,
        *,
        save_dir: Path | None = None,
        share: bool = False,
        sent: Callable[[Any], object | None] | None = None,
    ):
        self.server = server
        self.state = state
        self.bind = Binding(server, state, self.request_sync, sent)
        self.frame_intervals = RingBuffer(1, 2000)
        """Wall time between rendered frames (seconds), for measurements."""
        self.mesh_handed = 0.0
        """perf_counter() when the last surface mesh was handed to viser."""
        self._frame = 0
        self._seen: Versions | None = None
        self._inputs_key: tuple | None = None
        self._marks: Marks | None = None
        self._elevations: dict[tuple, float] = {}
        """The 3D view's elevation for each (view key, canvas) it was chosen for."""
        self._markers_key: tuple | None = None
        self._src: MeshSource = state.mesh_source()
        self._camera_key: tuple | None = None
        """(grid, height mode, height scale) the cameras were fitted to: a new region, another
        height mode or exaggeration refits them (a click's bump does not)."""
        self._last_fault, self._sync_requested, self._redraw_all = "", False, False
        self.top_view = False
        self.panel_shown = True
        """Whether browsers show the control panel over the canvas (not in a recording)."""
        self.trail_every, self._trail_drawn = 2, False
        """Frames between trail updates (the trail grows slowly; a recording asks for fewer)."""
        self._camera_known: set[int] = set()
        """Clients whose camera has reported its canvas (so that a view can be fitted)."""
        server.scene.set_up_direction("+z")
        self._build_gui(save_dir or scenarios_folder(), share)
        self._build_scene()
        self.clicks = Clicks(
            self.bind,
            lambda: self.run_panel.click_mode.value,
            drawing=self.run_panel.drawing,
            on_drawn=self.run_panel.drawn,
            on_select=self._select,
            picked=lambda: self.run_panel.vehicle,
        )
        server.scene.on_click()(self.clicks.on_click)
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)
        self.render_structure()
        self._seen = state.versions

    # -- building --------------------------------------------------------------------------------
    def _build_gui(self, save_dir: Path, share: bool) -> None:
        gui, bind = self.server.gui, self.bind
        gui.configure_theme(control_width="large", show_share_button=share)
        self.status = gui.add_markdown("starting...")
        tabs = gui.add_tab_group()
        tab = {
            name: tabs.add_tab(name, icon)
            for name, icon in (
                ("Run", viser.Icon.PLAYER_PLAY),
                ("Guide", viser.Icon.BOOK),
                ("Vehicle", viser.Icon.CAR),
                ("Surface", viser.Icon.CHART_AREA),
                ("Obstacles", viser.Icon.BARRIER_BLOCK),
                ("Scenario", viser.Icon.FILE),
                ("Plots", viser.Icon.CHART_LINE),
                ("Basins", viser.Icon.MAP),
            )
        }
        self.guide_panel = GuidePanel(bind, tab["Guide"], self.show_view)
        self.run_panel = RunPanel(
            bind,
            tab["Run"],
            self._draw_waypoints,
            {"top": self.set_top_view, "overlays": self._overlays_changed},
        )
        self.vehicle_panel = VehiclePanel(bind, tab["Vehicle"])
        self.surface_panel = SurfacePanel(bind, tab["Surface"])
        self.obstacles_panel = ObstaclesPanel(bind, tab["Obstacles"])
        self.files_panel = FilesPanel(bind, tab["Scenario"], save_dir)
        self.plots_panel = PlotsPanel(bind, tab["Plots"])
        self.basins_panel = BasinsPanel(bind, tab["Basins"])
        self.study_panel = StudyPanel(bind, tab["Basins"])
        self.presenter = Presenter(gui)
        self.run_panel.record.recorder.replay_view = lambda: self.camera_pose(panel=False)
        self.run_panel.present.on_click(self._present)

    def _build_scene(self) -> None:
        s = self.server.scene
        self.mesh = SurfaceMesh(s, self._src, self.basins_panel.mode)
        self._aim_cameras(move_clients=False)
        self.vehicle = vehicle_model(s, "/vehicle", self.state.scenario.vehicle)
        self._vehicle_key: tuple = (self.state.scenario.vehicle, None)
        n = self.state.trail_length
        fade = np.linspace(0.15, 1.0, n - 1)[:, None] * TRAIL_COLOUR
        colours = np.repeat(fade[:, None, :], 2, axis=1).astype(np.uint8)
        self.trail = s.add_line_segments(
            "/trail", np.zeros((n - 1, 2, 3), np.float32), colours, thickness=0.08
        )
        self.overlays = Overlays(s)
        self.markers = Markers(s, self._on_goal_drag)
        self.fleet = FleetView(s)
        self.ghosts = GhostView(s)

    # -- what other parts may ask ------------------------------------------------------------------
    def invalidate(self) -> None:
        """Redraw everything on the next frame (the mesh, the panels, the markers)."""
        self._redraw_all = True
        self.request_sync()

    def request_sync(self) -> None:
        """After a refused edit: rebuild the inputs from the state (on the render thread).

        Callbacks run on other threads while a frame renders: the request is a flag that the
        next frame takes, so none is lost to a frame in progress.
        """
        self._sync_requested = True

    def camera_pose(
        self, client=None, panel: bool = True
    ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """A view of the whole region from the south, above (or from the top), fitted to the
        part of ``client``'s canvas left of the panel: (position, look_at)."""
        src = self._src
        g = src.grid
        box = (g.x_min, g.x_max, g.y_min, g.y_max, float(src.Z.min()), float(src.Z.max()))
        # the mesh's own vertices (every few, and its edges), not its box's corners
        rows, cols = (np.unique(np.r_[0 : n : max(1, n // 40), n - 1]) for n in src.Z.shape)
        X, Y = np.meshgrid(g.xs[cols], g.ys[rows])
        points = np.column_stack([X.ravel(), Y.ravel(), src.Z[np.ix_(rows, cols)].ravel()])
        kwargs = {}
        if client is not None and canvas_known(client.camera):
            cam = client.camera
            kwargs = {"aspect": cam.aspect, "width_px": cam.image_width, "fov": cam.fov}
        if not panel:  # a recording's replay has no panel over the canvas
            kwargs["width_px"] = 0.0
        if self.top_view:
            view = fit_view(box, elevation=TOP, points=points, **kwargs)
            return view.position, view.look_at
        key = (self._view_key(src), tuple(sorted(kwargs.items())))
        if key not in self._elevations:  # once per region and canvas: the same on each ask
            if len(self._elevations) > 64:
                self._elevations.clear()
            self._elevations[key] = self._elevation_for(src, box, points, kwargs)
        view = fit_view(box, elevation=self._elevations[key], points=points, **kwargs)
        return view.position, view.look_at

    def _elevation_for(self, src: MeshSource, box: tuple, points: NDArray, kwargs) -> float:
        """The lowest of :data:`ELEVATIONS` from which the surface hides none of what must be
        seen; if each hides some, the one that hides the fewest (the vehicle, start and goal
        first). Tall pillars lean out in perspective from a steep view: it is not always best."""
        seen = self._must_see(src)
        scores = []
        for elevation in ELEVATIONS:
            eye = fit_view(box, elevation=elevation, points=points, **kwargs).position
            key, share = self._hidden(eye, seen)
            if key == 0 and share <= 0.1:
                return elevation
            scores.append((key, share, elevation))
        return min(scores)[2]

    def _must_see(self, src: MeshSource) -> tuple[NDArray, NDArray]:
        """The points a view must not hide, just above the mesh: the vehicle's start and its
        goal; and points of the paths (within the region, not atop a pillar or a bump). Not
        where the vehicle is now: the view of a region and canvas is the same whenever asked."""
        st = self.state
        key = [st.scenario.start_xy]
        goal = st.scenario.goal()
        if goal is not None:
            key.append(goal)
        path: list = []
        for line in st.marks().paths:  # (the scenario's now: the frame's may be the last one's)
            path += [tuple(p) for p in line[:: max(1, len(line) // 12)]]
        g = src.grid
        lift = 0.02 * max(g.x_max - g.x_min, g.y_max - g.y_min)

        def lifted(xy: list) -> NDArray:
            P = np.asarray(xy, dtype=float).reshape(-1, 2)
            inside = (P[:, 0] >= g.x_min) & (P[:, 0] <= g.x_max)
            P = P[inside & (P[:, 1] >= g.y_min) & (P[:, 1] <= g.y_max)]
            return np.column_stack([P, src.height(P[:, 0], P[:, 1]) + lift])

        way = lifted(path)
        lo, hi = float(src.Z.min()), float(src.Z.max())
        way = way[way[:, 2] <= lo + lift + 0.25 * (hi - lo)]  # not atop a pillar or a bump
        return lifted(key), way

    def _hidden(self, eye, seen: tuple[NDArray, NDArray]) -> tuple[int, float]:
        """How many of the key points the surface hides from ``eye``, and what share of the
        others (the mesh's first hit along the ray comes before the point)."""
        eye = np.asarray(eye, dtype=float)

        def hidden(p: NDArray) -> bool:
            hit = self.state.hit_point(eye, p - eye)
            far = float(np.linalg.norm(p - eye))
            return hit is not None and float(np.linalg.norm(hit - eye)) < 0.99 * far

        key, path = seen
        share = sum(hidden(p) for p in path) / len(path) if len(path) else 0.0
        return sum(hidden(p) for p in key), share

    def hit_point(self, origin, direction):
        return self.clicks.hit_point(origin, direction)

    # -- reacting to the user ----------------------------------------------------------------------
    def _select(self, oid: int) -> None:
        self.obstacles_panel.select(oid)
        self._markers_key = None

    def _draw_waypoints(self, points) -> None:
        self.markers.draw_waypoints(points, self._mesh_source().height)

    def _on_goal_drag(self, event) -> None:
        if self.bind.syncing():
            return
        x, y, theta = self.markers.pose()
        self.bind.edit(event, lambda: self.state.set_goal_pose(x, y, theta), self.request_sync)
        self._markers_key = None  # the gizmo back where the state has the goal

    def _aim_cameras(self, move_clients: bool) -> None:
        position, look_at = self.camera_pose(panel=self.panel_shown)
        self.server.initial_camera.position = position
        self.server.initial_camera.look_at = look_at
        if move_clients:
            for client in self.server.get_clients().values():
                self.aim(client)
        self._camera_key = self._view_key(self._src)

    def show_view(self, camera: tuple[float, ...]) -> None:
        """Every browser's camera at ``camera`` (position, then the look-at point), or fitted
        to the region for none (a bookmark's view)."""
        if not camera:
            self.refit_cameras()
            return
        position, look_at = np.asarray(camera[:3], float), np.asarray(camera[3:], float)
        for client in self.server.get_clients().values():
            with client.atomic():  # position first: setting it carries the look-at along
                client.camera.position = position
                client.camera.look_at = look_at

    def refit_cameras(self) -> None:
        """Fit the initial camera and every browser's to the region now."""
        self._aim_cameras(move_clients=True)

    @staticmethod
    def _view_key(src: MeshSource) -> tuple:
        return (src.grid, src.shape.mode, round(src.shape.z_scale, 9))

    def aim(self, client) -> None:
        """Fit ``client``'s camera to the region (once its camera has reported its canvas)."""
        if client.client_id not in self._camera_known:
            return  # the first camera report will aim it
        position, look_at = self.camera_pose(
            client, panel=client.client_id not in self.presenter.clients
        )
        with client.atomic():  # position first: setting it carries the look-at along
            client.camera.position = position
            client.camera.look_at = look_at

    def _on_connect(self, client) -> None:
        """The first browser starts the run; every browser's view is fitted to its canvas."""
        self.state.viewer_connected()

        def first_report(camera) -> None:
            if client.client_id in self._camera_known:
                return
            self._camera_known.add(client.client_id)
            self.aim(client)

        client.camera.on_update(first_report)

    def _on_disconnect(self, client) -> None:
        self._camera_known.discard(client.client_id)
        self.presenter.clients.discard(client.client_id)

    def _overlays_changed(self) -> None:
        self.mesh.show_contours = self.run_panel.show_contours.value
        self.mesh.show_arrows = self.run_panel.show_arrows.value

    def set_top_view(self, top: bool) -> None:
        """Look straight down (contours, paths and obstacles read as a map), or the 3D view."""
        self.top_view = top
        self._src = self.state.mesh_source()
        for client in self.server.get_clients().values():
            self.aim(client)

    # -- rendering ---------------------------------------------------------------------------------
    def _mesh_source(self) -> MeshSource:
        if self._src.version != self.state.surface_version:
            self._src = self.state.mesh_source()
        return self._src

    def render_structure(self) -> None:
        """The panels whose shape depends on the scenario: vehicle, strategy, terms, plots."""
        self.vehicle_panel.build()
        self.surface_panel.build()
        self.plots_panel.build()
        self.obstacles_panel.refresh()
        self.run_panel.sync()
        self.files_panel.sync()
        self.guide_panel.sync()

    def render(self) -> None:
        if self._sync_requested:  # taken first: a request made during this frame stays set
            self._sync_requested = False
            self._seen = None
            self.obstacles_panel.invalidate()
            if self._redraw_all:
                self._redraw_all = False
                self._markers_key = None
                self.mesh.key = None
        src = self._mesh_source()
        if self.mesh.redraw(src, self.basins_panel.mode):  # first: what a click waits to see
            self.mesh_handed = time.perf_counter()
            self.mesh.draw_overlays()
        self.run_panel.draw_colour_bar(src, self.basins_panel.shown_mode(src))
        snap = self.state.snapshot()
        v, seen = snap.versions, self._seen
        if seen is None or v.structure != seen.structure:
            self.render_structure()
        elif v.obstacles != seen.obstacles:
            self.obstacles_panel.refresh()
        st = self.state
        d = st.display
        inputs_key = (
            v,
            st.speed,
            st.loop,
            st.restart_on_edit,
            d.mode,
            d.exaggeration,
            d.resolution,
        )
        if inputs_key != self._inputs_key:  # every bound input follows the state
            self.bind.refresh()
            self._inputs_key = inputs_key
        if self._view_key(src) != self._camera_key:
            self._aim_cameras(move_clients=self._camera_key is not None)
        selected = self.obstacles_panel.selected
        marks_key = (v.edit, src.version, snap.switches, selected, self.state.sim.stuck_at)
        if marks_key != self._markers_key:
            self._marks = self.state.marks()
            self.markers.draw(self._marks, src, selected, self.bind.quietly)
            self._markers_key = marks_key
        self._seen = v
        scenario = self.state.scenario
        colour = colour_of(0) if scenario.others else None  # in a fleet, each its colour
        if (scenario.vehicle, colour) != self._vehicle_key:
            self.vehicle.remove()
            self.vehicle = vehicle_model(self.server.scene, "/vehicle", scenario.vehicle, colour)
            self._vehicle_key = (scenario.vehicle, colour)
        self.state.keep_in_view(float(snap.y[0]), float(snap.y[1]))  # (next frame: the mesh)
        with self.server.atomic():
            self._draw_vehicle(snap, src)
            self.fleet.draw(scenario, snap, src)
            self.ghosts.draw(scenario, snap, src)
        self._draw_status(snap)
        self._draw_presenter(snap, src)
        self.basins_panel.draw()
        self.study_panel.draw()
        if self._frame % 4 == 0:
            self.plots_panel.draw(self.run_panel.vehicle)
        self._frame += 1

    def _draw_vehicle(self, snap: Snapshot, src: MeshSource) -> None:
        n = self.vehicle.vehicle.n
        q = snap.y[:n]
        zc = float(src.height(q[0], q[1]))
        self.vehicle.update(q, zc)
        # the trail at half the frame rate: it grows slowly (~14 kB a message to every browser)
        m = self.state.trail_length
        if len(snap.trail) >= 2 and self._frame % self.trail_every == 0:
            z = src.height(snap.trail[:, 0], snap.trail[:, 1]) + 0.05
            P = np.column_stack([snap.trail, z]).astype(np.float32)
            if len(P) < m:  # oldest to newest, padded with the oldest point
                P = np.concatenate([np.repeat(P[:1], m - len(P), axis=0), P])
            self.trail.points = np.stack([P[:-1], P[1:]], axis=1)
            self._trail_drawn = True
        elif len(snap.trail) < 2 and self._trail_drawn:  # reset or reloaded: no old trail
            self.trail.points = np.tile(np.array([q[0], q[1], zc], np.float32), (m - 1, 2, 1))
            self._trail_drawn = False
        self.overlays.update(
            q, zc, snap.V_grad, self.vehicle.vehicle.rho, **self.run_panel.overlays
        )

    def _draw_presenter(self, snap: Snapshot, src: MeshSource) -> None:
        basins = self.basins_panel
        bar = basins.shown_bar if basins.shown_mode(src) is not None else self.run_panel.bar
        shown = {
            **self.run_panel.overlays,
            "contours": bool(self.run_panel.show_contours.value),
        }
        tags = legend_tags(self._marks, snap, shown) if self._marks is not None else []
        self.presenter.draw(self._frame, snap, self.state.scenario.duration, bar, tags)

    def _present(self, event) -> None:
        """The button (or key P) of one browser: presenter mode on or off there, its camera
        fitted to the canvas it now has (the whole page, or left of the panel)."""
        client = event.client
        if client is not None:
            self.presenter.toggle(client.client_id)
            self.aim(client)

    def _draw_status(self, snap: Snapshot) -> None:
        k = self.run_panel.vehicle
        q = snap.y if k == 0 or k > len(snap.others) else snap.others[k - 1]
        who = f"vehicle {k + 1}: " if snap.others else ""
        self.run_panel.draw(snap, self.state.marks_so_far())
        speed = (
            f"speed {snap.speed_actual:.2f}x (requested {snap.speed_requested:.2f}x)"
            if snap.playing
            else "paused"
        )
        duration = self.state.scenario.duration
        text = (
            f"**t = {snap.t:.2f} s** of {duration:g} · phase *{snap.phase}* · {speed}"
            f"{' · ' + snap.loop + ' loop' if snap.loop else ''}  \n"
            f"{who}x = {q[0]:.3f}, y = {q[1]:.3f}, θ = {wrapped(float(q[2])):.3f}  \n"
            f"{plain(snap.status)}"
        )
        if self.status.content != text:
            self.status.content = text

    def _guarded(self, what: str, work) -> None:
        """Run one part of a frame. A fault pauses the run with a one-line cause in the status
        line; it is logged with its traceback and every browser is told, once per cause."""
        try:
            work()
        except Exception as exc:
            cause = f"{what} error: {type(exc).__name__}: {exc}"
            self.state.fault(cause)
            if cause != self._last_fault:
                self._last_fault = cause
                log.exception("%s failed", what)
                for client in self.server.get_clients().values():
                    self.bind.notify(client, "Paused", self.state.status)

    # -- the loop ----------------------------------------------------------------------------------
    def run(self, stop: threading.Event, fps: float = 50.0) -> None:
        """Advance the simulation and draw, paced so that viser's send thread is never starved.

        Nothing stops the loop: a fault in a step or a frame pauses the run, is logged with its
        traceback and is shown in the status line, and the loop goes on serving.
        """
        period = 1.0 / fps
        last = time.perf_counter()
        prev_frame = None
        while not stop.is_set():
            now = time.perf_counter()
            wall_dt, last = min(now - last, 0.25), now
            self._guarded("step", lambda dt=wall_dt: self.state.advance(dt))
            self._guarded("display", self.render)
            self._guarded("recording", self.run_panel.record.draw)
            end = time.perf_counter()
            if prev_frame is not None:
                self.frame_intervals.append([end - prev_frame])
            prev_frame = end
            stop.wait(max(0.004, period - (end - now)))
