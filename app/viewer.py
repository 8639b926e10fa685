"""The viser front end: the surface, the rolling disk, the controls and the plots.

Callbacks only ask :class:`app.state.AppState` for changes (which validates them under its
lock); one render loop reads a snapshot of the state and updates the scene and the GUI. A
refused edit is shown to the browser that made it, and its input goes back to the state's value.
"""

from __future__ import annotations

import functools
import math
import re
import threading
import time
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path
from typing import ClassVar

import numpy as np
import viser
import viser.uplot

from app.builtins import BUILTINS
from app.glb import mesh_glb, srgb_to_linear
from app.scenario import (
    DescentSpec,
    FollowSpec,
    NavigateSpec,
    OrientSettleSpec,
    ParkSpec,
    ScenarioError,
    dumps,
    load,
    loads,
    save,
)
from app.state import RANGES, AppState, EditError, RingBuffer, controllability_text
from dynamics.vehicles import VEHICLES, TwoWheeledRobot
from surfaces import TERM_KINDS
from surfaces.colormap import colormap, lut, lut_index

COLOUR_MODES = ("V*", "basin: final distance", "basin: time to reach")
"""What the surface's colours show (the basin modes after a basin map is computed)."""

CLICK_MODES = (
    "place obstacle",
    "draw path",
    "remove obstacle",
    "select obstacle",
    "set start",
    "set goal",
    "nothing",
)
TERM_LABELS = {
    "goal": "goal bowl",
    "line": "line trough",
    "path": "path trough (PT-1/PT-2)",
    "drive": "drive -c x",
    "curve": "curve trough (waypoints)",
    "curve_drive": "drive along curve",
    "barrier": "keep-out barrier",
    "obstacle": "Gaussian obstacle",
}
_SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


@functools.cache
def _linear_lut(name: str) -> np.ndarray:
    """A colour map's lookup table converted once to glTF's linear colours."""
    return srgb_to_linear(lut(name))


def _quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )


def wheel_quaternion(theta: float, phi: float):
    """Rz(θ)·Rx(π/2)·Rz(−φ): axle horizontal, perpendicular to the heading, rolled by φ."""
    qz = (math.cos(theta / 2), 0.0, 0.0, math.sin(theta / 2))
    qx = (math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0)
    qr = (math.cos(-phi / 2), 0.0, 0.0, math.sin(-phi / 2))
    return _quat_mul(_quat_mul(qz, qx), qr)


def scenarios_folder() -> Path:
    """Where the GUI saves scenario files: $XDG_DATA_HOME/virtual-surfaces/scenarios."""
    import os

    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "virtual-surfaces" / "scenarios"


class Viewer:
    """Binds one :class:`AppState` to one viser server (shared by every browser)."""

    def __init__(self, server: viser.ViserServer, state: AppState, *, save_dir: Path | None = None):
        self.server = server
        self.state = state
        self.save_dir = save_dir or scenarios_folder()
        self._local = threading.local()
        self._seen = (-1, -1, -1)
        self._dynamic: list = []
        self._frame = 0
        self.frame_intervals = RingBuffer(1, 2000)
        """Wall time between rendered frames (seconds), for measurements."""
        self.selected_obstacle: int | None = None
        self.mesh_handed = 0.0
        self._colour_version = 0
        self._mesh_key = None
        """perf_counter() when the last surface mesh was handed to viser."""
        server.scene.set_up_direction("+z")
        self._camera_grid = None
        self._build_scene()
        self._build_gui()
        self._draw_markers()
        with state.lock:
            self._seen = (state.structure_version, state.obstacle_version, state.surface_version)
            self._mesh_key = (state.surface_version, self._colour_version)
        server.scene.on_click()(self._on_click)

    # -- helpers ---------------------------------------------------------------------------------
    def _syncing(self) -> bool:
        return getattr(self._local, "syncing", False)

    def _set(self, handle, value) -> None:
        """Set a GUI value from the state without re-entering its callback."""
        self._local.syncing = True
        try:
            if handle.value != value:
                handle.value = value
        finally:
            self._local.syncing = False

    def _notify(self, client, title: str, body: str, error: bool = True) -> None:
        if client is not None:
            client.add_notification(
                title, body, auto_close_seconds=6.0, color="red" if error else "blue"
            )

    def _edit(self, event, fn: Callable, revert: Callable | None = None) -> bool:
        """Run one state edit for a GUI event; on refusal tell that browser and revert the input."""
        if self._syncing():
            return False
        try:
            fn()
            return True
        except (EditError, ScenarioError) as exc:
            self._notify(getattr(event, "client", None), "Not applied", str(exc))
            if revert is not None:
                revert()
            return False

    def _number(
        self,
        folder,
        label: str,
        value: float,
        key: str,
        on_change: Callable,
        step: float | None = None,
        revert: Callable | None = None,
        slider: bool = False,
    ):
        """A number input (or a slider) whose range is the state's RANGES[key]."""
        lo, hi = RANGES[key]
        with folder:
            if slider:
                h = self.server.gui.add_slider(
                    label, lo, hi, step or 0.1, float(np.clip(value, lo, hi))
                )
            else:
                h = self.server.gui.add_number(
                    label, float(value), min=lo, max=hi, step=step or _step_for(lo, hi)
                )

        def cb(event, h=h):
            self._edit(event, lambda: on_change(h.value), revert or (lambda: None))

        h.on_update(cb)
        return h

    # -- scene -----------------------------------------------------------------------------------
    def _build_scene(self) -> None:
        s = self.server.scene
        self.mesh = s.add_glb("/surface", self._surface_glb())
        self._aim_cameras(move_clients=False)
        self.grid_handle = None
        self._grid_key = None
        self._place_grid()
        rho = self.state.scenario.vehicle.rho
        self.disk = s.add_frame("/disk", show_axes=False)
        self._build_disk(rho)
        n = self.state.trail.size
        fade = np.linspace(0.15, 1.0, n - 1)[:, None] * np.array([230, 80, 30])
        self._trail_colors = np.repeat(fade[:, None, :], 2, axis=1).astype(np.uint8)
        self.trail = s.add_line_segments(
            "/trail", np.zeros((n - 1, 2, 3), np.float32), self._trail_colors, thickness=0.08
        )
        self.overlays = s.add_arrows(
            "/overlays",
            np.zeros((4, 2, 3), np.float32),
            np.zeros((4, 3), np.uint8),
            shaft_radius=0.06,
            head_radius=0.16,
            head_length=0.35,
        )
        self.spin_arc = s.add_spline_catmull_rom(
            "/spin_arc", np.zeros((12, 3)), color=(40, 160, 60), thickness=0.06
        )
        self.labels = {
            k: s.add_label(f"/label_{k}", k, font_screen_scale=0.8) for k in ("X1", "X2")
        }
        self.goal = s.add_icosphere("/goal", radius=0.35, color=(250, 200, 20))
        self.obstacle_points = s.add_point_cloud(
            "/obstacles",
            np.zeros((1, 3), np.float32),
            colors=(220, 30, 30),
            point_size=0.3,
            point_shape="circle",
        )
        self.start_marker = s.add_icosphere("/start", radius=0.2, color=(40, 110, 220))
        self.switch_markers = s.add_point_cloud(
            "/switches",
            np.zeros((1, 3), np.float32),
            colors=(255, 140, 0),
            point_size=0.45,
            point_shape="diamond",
            visible=False,
        )
        self.drawn_points = s.add_point_cloud(
            "/drawn",
            np.zeros((1, 3), np.float32),
            colors=(20, 200, 255),
            point_size=0.35,
            point_shape="circle",
            visible=False,
        )
        self.goal_pose = s.add_transform_controls(
            "/goal_pose", scale=2.5, disable_sliders=True, visible=False
        )
        s.add_arrows(
            "/goal_pose/heading",
            np.array([[[0, 0, 0.1], [2.0, 0, 0.1]]], np.float32),
            (250, 200, 20),
            shaft_radius=0.07,
            head_radius=0.2,
            head_length=0.4,
        )
        self.goal_pose.on_update(self._on_goal_drag)

    def _add_wheel(self, path: str, rho: float, width: float, **kw) -> None:
        """A wheel along its local z (tyre, two spokes, a red mark on the rim) under ``path``."""
        s = self.server.scene
        frame = s.add_frame(path, show_axes=False, **kw)
        s.add_cylinder(f"{path}/tyre", radius=rho, height=width, color=(60, 60, 70))
        for k, dims in enumerate(((2 * rho * 0.95, 0.12 * rho, width * 1.07),
                                  (0.12 * rho, 2 * rho * 0.95, width * 1.07))):  # fmt: skip
            s.add_box(f"{path}/spoke{k + 1}", dimensions=dims, color=(240, 240, 240))
        s.add_icosphere(f"{path}/mark", radius=0.16 * rho, color=(250, 60, 40),
                        position=(0.85 * rho, 0.0, 0.55 * width))  # fmt: skip
        return frame

    def _add_robot(self, path: str, v: TwoWheeledRobot, body=(90, 130, 200)):
        """The robot under ``path``: a body, a nose (its heading) and two wheels that turn."""
        s, rho = self.server.scene, v.rho
        frame = s.add_frame(path, show_axes=False)
        s.add_box(f"{path}/body", dimensions=(0.9 * v.d, 0.7 * v.d, 0.6 * rho), color=body,
                  position=(0.0, 0.0, 0.1 * rho))  # fmt: skip
        s.add_icosphere(f"{path}/nose", radius=0.12 * v.d, color=(250, 200, 40),
                        position=(0.45 * v.d, 0.0, 0.45 * rho))  # fmt: skip
        width = 0.18 * v.d
        wheels = {
            side: self._add_wheel(f"{path}/wheel_{side}", rho, width, position=(0.0, y, 0.0))
            for side, y in (("R", -0.5 * v.d), ("L", 0.5 * v.d))
        }
        return frame, wheels

    def _pose(self, frame, wheels, v, q, z: float) -> None:
        """Place a vehicle model at configuration q with its contact point at height z."""
        x, y, th = float(q[0]), float(q[1]), float(q[2])
        frame.position = (x, y, z + v.rho)
        if wheels is not None:  # the robot: body yawed by θ, each wheel rolled by its ψ
            frame.wxyz = (math.cos(th / 2), 0.0, 0.0, math.sin(th / 2))
            wheels["R"].wxyz = wheel_quaternion(0.0, float(q[3]))
            wheels["L"].wxyz = wheel_quaternion(0.0, float(q[4]))
        else:
            frame.wxyz = wheel_quaternion(th, float(q[3]))

    def _build_disk(self, rho: float) -> None:
        """The vehicle's model: the disk, or the robot's body and two wheels that turn."""
        s = self.server.scene
        for name in ("/disk/wheel", "/robot"):
            try:
                s.remove_by_name(name)
            except Exception:
                pass
        v = self.state.scenario.vehicle
        if isinstance(v, TwoWheeledRobot):
            self.disk.visible = False
            self.robot, self._wheels = self._add_robot("/robot", v)
        else:
            self.disk.visible = True
            self._add_wheel("/disk/wheel", rho, 0.3 * rho)
        self._disk_rho = rho
        self._model = v  # last: the model is complete once this says so

    def _ensure_model(self) -> None:
        v = self.state.scenario.vehicle
        if v != self._model:
            self._build_disk(v.rho)

    def camera_pose(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """A view of the whole region from the south, above: (position, look_at)."""
        g = self.state.grid
        cx, cy = (g.x_min + g.x_max) / 2, (g.y_min + g.y_max) / 2
        size = max(g.x_max - g.x_min, g.y_max - g.y_min)
        return (cx, cy - 0.85 * size, 0.75 * size), (cx, cy, 0.0)

    def _aim_cameras(self, move_clients: bool) -> None:
        position, look_at = self.camera_pose()
        self.server.initial_camera.position = position
        self.server.initial_camera.look_at = look_at
        if move_clients:
            for client in self.server.get_clients().values():
                client.camera.position = position
                client.camera.look_at = look_at
        self._camera_grid = self.state.grid

    def _place_grid(self) -> None:
        g = self.state.grid
        z0 = float(self.state.display_z(self.state.heightfield.V.min())) - 0.05
        key = (g, round(z0, 6))
        if self.grid_handle is not None and key == self._grid_key:
            return  # the same ground: nothing to send
        self._grid_key = key
        if self.grid_handle is not None:
            self.grid_handle.remove()
        self.grid_handle = self.server.scene.add_grid(
            "/ground",
            width=g.x_max - g.x_min,
            height=g.y_max - g.y_min,
            plane="xy",
            cell_size=1.0,
            section_size=5.0,
            position=((g.x_min + g.x_max) / 2, (g.y_min + g.y_max) / 2, z0),
        )

    def _surface_glb(self) -> bytes:
        st = self.state
        with st.lock:
            hf = st.heightfield
            V = hf.V  # new arrays: the grid may change after the lock is released
            gx, gy = hf.gradient
            zs, v_ref, (lo, hi) = st.z_scale, st.v_ref, st.v_range
            g = st.grid
        verts = self._vertex_template(g).copy()  # x, y fixed for the grid; z below
        z = zs * (V - v_ref)
        verts[..., 2] = z
        # unit normals of z = zs V: (−zs V_x, −zs V_y, 1) / |…|
        normals = np.empty_like(verts)
        k = 1.0 / np.sqrt(1.0 + (zs * zs) * (gx * gx + gy * gy))
        normals[..., 2] = k
        normals[..., 0] = (-zs) * gx * k
        normals[..., 1] = (-zs) * gy * k
        colors = self._surface_colors(V, lo, hi)
        faces = self._faces(g.nx, g.ny)
        bounds = ([g.x_min, g.y_min, float(z.min())], [g.x_max, g.y_max, float(z.max())])
        return mesh_glb(verts.reshape(-1, 3), faces, colors, normals.reshape(-1, 3), bounds=bounds,
                        linear=True)  # fmt: skip

    _template: ClassVar[tuple] = (None, None)

    @classmethod
    def _vertex_template(cls, g) -> np.ndarray:
        if cls._template[0] != g:
            verts = np.zeros((g.ny, g.nx, 3), np.float32)
            verts[..., 0] = np.linspace(g.x_min, g.x_max, g.nx)[None, :]
            verts[..., 1] = np.linspace(g.y_min, g.y_max, g.ny)[:, None]
            cls._template = (g, verts)
        return cls._template[1]

    _faces_cache: ClassVar[dict] = {}

    @classmethod
    def _faces(cls, nx: int, ny: int) -> bytes:
        key = (nx, ny)
        if key not in cls._faces_cache:
            idx = np.arange(nx * ny).reshape(ny, nx)
            a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
            c, d = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
            cls._faces_cache[key] = (
                np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
                .astype(np.uint32)
                .tobytes()
            )  # the GLB index buffer, the same at every edit
        return cls._faces_cache[key]

    # -- GUI -------------------------------------------------------------------------------------
    def _build_gui(self) -> None:
        gui = self.server.gui
        gui.configure_theme(control_width="large")
        self.status = gui.add_markdown("starting...")
        tabs = gui.add_tab_group()
        self.tab_run = tabs.add_tab("Run", viser.Icon.PLAYER_PLAY)
        self.tab_vehicle = tabs.add_tab("Vehicle", viser.Icon.CAR)
        self.tab_surface = tabs.add_tab("Surface", viser.Icon.CHART_AREA)
        self.tab_obstacles = tabs.add_tab("Obstacles", viser.Icon.BARRIER_BLOCK)
        self.tab_scenario = tabs.add_tab("Scenario", viser.Icon.FILE)
        self.tab_plots = tabs.add_tab("Plots", viser.Icon.CHART_LINE)
        self.tab_basins = tabs.add_tab("Basins", viser.Icon.MAP)
        self._build_run_tab()
        self._build_obstacles_tab()
        self._build_basins_tab()
        self._build_scenario_tab()
        self._build_plots()
        self._rebuild_dynamic()

    def _build_run_tab(self) -> None:
        gui, st = self.server.gui, self.state
        with self.tab_run:
            self.play = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE)
            self.step_button = gui.add_button("Step", icon=viser.Icon.PLAYER_TRACK_NEXT)
            self.reset_button = gui.add_button("Reset", icon=viser.Icon.REFRESH)
            self.speed = gui.add_slider("Speed (x real time)", 0.1, 10.0, 0.1, st.speed)
            self.click_mode = gui.add_dropdown(
                "Click on surface", CLICK_MODES, initial_value=CLICK_MODES[0]
            )
            self.show_force = gui.add_checkbox("Show virtual force", True)
            self.show_heading = gui.add_checkbox("Show heading", True)
            self.show_fields = gui.add_checkbox("Show X1, X2 at the disk", False)
            self.exaggeration = gui.add_slider("Vertical exaggeration", 0.05, 5.0, 0.05, 1.0)
            self.resolution = gui.add_dropdown(
                "Mesh resolution", ("64", "128", "192", "256"), initial_value=str(st.resolution)
            )
            self.fit_button = gui.add_button("Fit view to scenario")
            with gui.add_folder("Draw a path (click mode 'draw path')"):
                self.path_speed = gui.add_slider("path speed", 0.1, 3.0, 0.1, 1.0)
                self.path_closed = gui.add_checkbox("closed loop", False)
                self.path_finish = gui.add_button("Finish path")
                self.path_cancel = gui.add_button("Clear drawn points")
                self.path_info = gui.add_markdown("0 points drawn")
        self.drawing: list[tuple[float, float]] = []

        @self.path_finish.on_click
        def _(event) -> None:
            pts = list(self.drawing)
            if self._edit(event, lambda: st.set_path(pts, self.path_closed.value,
                                                     self.path_speed.value)):  # fmt: skip
                self.drawing.clear()
                self._draw_drawing()

        @self.path_cancel.on_click
        def _(event) -> None:
            self.drawing.clear()
            self._draw_drawing()

        @self.play.on_click
        def _(event) -> None:
            self._edit(event, lambda: st.set_playing(not st.playing))

        @self.step_button.on_click
        def _(event) -> None:
            self._edit(event, st.step_once)

        @self.reset_button.on_click
        def _(event) -> None:
            self._edit(event, st.reset)

        @self.speed.on_update
        def _(event) -> None:
            self._edit(
                event,
                lambda: st.set_speed(self.speed.value),
                lambda: self._set(self.speed, st.speed),
            )

        @self.exaggeration.on_update
        def _(event) -> None:
            self._edit(
                event,
                lambda: st.set_exaggeration(self.exaggeration.value),
                lambda: self._set(self.exaggeration, st.exaggeration),
            )

        @self.resolution.on_update
        def _(event) -> None:
            self._edit(event, lambda: st.set_resolution(int(self.resolution.value)))

        @self.fit_button.on_click
        def _(event) -> None:
            self._edit(event, st.refit)

    def _build_basins_tab(self) -> None:
        gui, st = self.server.gui, self.state
        with self.tab_basins:
            gui.add_markdown(
                "Simulate a grid of starts over the region shown, in a background process, and "
                "colour the surface by where each start ends."
            )
            self.basin_n = gui.add_dropdown(
                "starts per side", ("25", "50", "100"), initial_value="50"
            )
            self.basin_t = gui.add_slider("simulated time (s)", 5.0, 120.0, 5.0, 60.0)
            self.basin_go = gui.add_button("Compute basin map", icon=viser.Icon.MAP)
            self.basin_cancel = gui.add_button("Cancel")
            self.colour_by = gui.add_dropdown("Colour the surface by", COLOUR_MODES,
                                              initial_value=COLOUR_MODES[0])  # fmt: skip
            self.basin_info = gui.add_markdown(st.basin_status)

        @self.basin_go.on_click
        def _(event) -> None:
            self._edit(event, lambda: st.start_basins(int(self.basin_n.value), self.basin_t.value))

        @self.basin_cancel.on_click
        def _(event) -> None:
            st.cancel_basins()

        @self.colour_by.on_update
        def _(event) -> None:
            if self.colour_by.value not in COLOUR_MODES:
                return
            self._colour_version += 1  # recolour on the next frame

    def _surface_colors(self, V, lo: float, hi: float) -> np.ndarray:
        """Per-vertex linear colours (glTF's): V* through the colour map, or a basin map."""
        st = self.state
        mode = self.colour_by.value if hasattr(self, "colour_by") else COLOUR_MODES[0]
        with st.lock:
            basin = st.basin
            g = st.grid
        if mode == COLOUR_MODES[0] or basin is None:
            t = (V - lo) * (1.0 / (hi - lo)) if hi > lo else np.zeros_like(V)
            return _linear_lut("viridis")[lut_index(t.ravel())]
        from scipy.interpolate import RegularGridInterpolator

        X, Y = np.meshgrid(np.linspace(g.x_min, g.x_max, g.nx), np.linspace(g.y_min, g.y_max, g.ny))
        pts = np.column_stack([Y.ravel(), X.ravel()])

        def on_mesh(values, method):
            f = RegularGridInterpolator((basin.ys, basin.xs), values, method=method,
                                        bounds_error=False, fill_value=None)  # fmt: skip
            return f(pts)

        if mode == COLOUR_MODES[1]:
            d = np.log10(np.maximum(basin.distance[0], 1e-6))
            lo_d = math.log10(basin.tol) - 1.0
            hi_d = max(float(d.max()), lo_d + 1.0)
            colors = colormap(np.clip((on_mesh(d, "linear") - lo_d) / (hi_d - lo_d), 0, 1))
        else:
            reached = on_mesh(basin.reached[0].astype(float), "nearest") > 0.5
            t = np.where(basin.reached[0], basin.time[0], 0.0) / basin.t_end
            colors = colormap(np.clip(on_mesh(t, "linear"), 0, 1), "coolwarm")
            colors[~reached] = (150, 150, 150)
        colors[on_mesh(basin.stuck[0].astype(float), "nearest") > 0.5] = (220, 30, 30)
        return srgb_to_linear(colors)

    def _build_scenario_tab(self) -> None:
        gui, st = self.server.gui, self.state
        with self.tab_scenario:
            self.builtin = gui.add_dropdown(
                "Built-in",
                tuple(BUILTINS),
                initial_value=(st.scenario.name if st.scenario.name in BUILTINS else None),
            )
            self.load_builtin = gui.add_button("Load built-in")
            self.upload = gui.add_upload_button("Load file (.toml)", mime_type=".toml")
            self.save_name = gui.add_text("Save as", st.scenario.name or "scenario")
            self.save_button = gui.add_button("Save (download and keep)")
            gui.add_markdown(f"Saved files go to `{self.save_dir}`.")

        @self.load_builtin.on_click
        def _(event) -> None:
            self._edit(event, lambda: st.load(BUILTINS[self.builtin.value]))

        @self.upload.on_upload
        def _(event) -> None:
            f = self.upload.value

            def do():
                if len(f.content) > 10_000_000:
                    raise ScenarioError(f"{f.name}: larger than 10 MB")
                try:
                    text = f.content.decode("utf-8")
                except UnicodeDecodeError as exc:
                    raise ScenarioError(f"{f.name}: not UTF-8 text (byte {exc.start})") from None
                st.load(loads(text))

            if self._edit(event, do):
                self._notify(event.client, "Loaded", f.name, error=False)

        @self.save_button.on_click
        def _(event) -> None:
            name = self.save_name.value.strip()
            if name.endswith(".toml"):
                name = name[:-5]

            def do():
                if not _SAFE_NAME.match(name) or ".." in name:
                    raise ScenarioError(
                        f"file name {name!r}: use letters, digits, '_', '-', '.' only (no folders)"
                    )
                with st.lock:
                    scenario = st.scenario
                self.save_dir.mkdir(parents=True, exist_ok=True)
                path = self.save_dir / f"{name}.toml"
                save(scenario, path)
                if event.client is not None:
                    event.client.send_file_download(f"{name}.toml", dumps(scenario).encode())
                self._notify(event.client, "Saved", str(path), error=False)

            self._edit(event, do)

    def _build_plots(self) -> None:
        gui = self.server.gui
        empty = np.zeros(2)
        with self.tab_plots:
            self.plot_state = gui.add_uplot(
                data=(empty, empty, empty, empty, empty),
                series=(
                    viser.uplot.Series(label="t"),
                    viser.uplot.Series(label="x", stroke="#1f77b4", width=2),
                    viser.uplot.Series(label="y", stroke="#ff7f0e", width=2),
                    viser.uplot.Series(label="theta", stroke="#2ca02c", width=2),
                    viser.uplot.Series(label="phi", stroke="#d62728", width=2),
                ),
                title="configuration",
                aspect=1.6,
            )
            self.plot_tau = gui.add_uplot(
                data=(empty, empty, empty),
                series=(
                    viser.uplot.Series(label="t"),
                    viser.uplot.Series(label="tau_theta", stroke="#9467bd", width=2),
                    viser.uplot.Series(label="tau_phi", stroke="#8c564b", width=2),
                ),
                title="torques",
                aspect=1.6,
            )
            self.plot_energy = gui.add_uplot(
                data=(empty, empty, empty),
                series=(
                    viser.uplot.Series(label="t"),
                    viser.uplot.Series(label="V* + kinetic", stroke="#17becf", width=2),
                    viser.uplot.Series(
                        label="W = V* + (m rho^2 + J_roll) phidot^2 / 2", stroke="#e377c2", width=2
                    ),
                ),
                title="energy (W never increases)",
                aspect=1.6,
            )

    def _clear_dynamic(self) -> None:
        for h in self._dynamic:
            try:
                h.remove()
            except Exception:
                pass
        self._dynamic = []

    def _folder(self, tab, label: str):
        with tab:
            f = self.server.gui.add_folder(label)
        self._dynamic.append(f)
        return f

    def _rebuild_dynamic(self) -> None:
        """(Re)build the controls whose shape depends on the scenario: vehicle, gains, terms."""
        self._clear_dynamic()
        self.gain_sliders: dict = {}
        self.term_widgets: dict = {}
        st = self.state
        with st.lock:
            s = st.scenario
            terms = [(i, t) for i, t in st.terms() if t.kind != "obstacle"]
        gui = self.server.gui
        # vehicle
        fv = self._folder(self.tab_vehicle, f"Vehicle: {s.vehicle.name}")
        with fv:  # removed with their folder
            kind = gui.add_dropdown("vehicle", tuple(VEHICLES), initial_value=s.vehicle_kind)
            self.controllability = gui.add_markdown(controllability_text(s.vehicle))
        kind.on_update(lambda e, h=kind: self._edit(e, lambda: st.set_vehicle_kind(h.value),
                                                    revert=self._request_sync))  # fmt: skip
        for f in (fld.name for fld in fields(s.vehicle)):
            self._number(
                fv,
                f,
                getattr(s.vehicle, f),
                f,
                lambda v, f=f: st.set_vehicle_param(f, v),
                revert=self._request_sync,
            )
        # strategy and gains
        fs = self._folder(self.tab_vehicle, "Strategy and gains")
        with fs:
            strat = gui.add_dropdown(
                "Strategy", AppState.STRATEGY_KINDS, initial_value=s.strategy.kind
            )

        @strat.on_update
        def _(event) -> None:
            self._edit(event, lambda: st.set_strategy_kind(strat.value), self._request_sync)

        if isinstance(s.strategy, DescentSpec):
            self._gain_controls(fs, s.strategy.gains, None)
        elif isinstance(s.strategy, FollowSpec | NavigateSpec):
            names = ("a", "K_theta", "b", "k_n")
            if isinstance(s.strategy, NavigateSpec):
                names = ("x_f", "y_f", "c", *names)
            for name in names:
                self._number(fs, name, getattr(s.strategy, name), name,
                             lambda v, n=name: st.set_strategy_param(n, v),
                             revert=self._request_sync)  # fmt: skip
        elif isinstance(s.strategy, ParkSpec):
            with fs:
                self._dynamic.append(
                    gui.add_markdown(
                        "Park: reach the line through the goal, turn to theta_f on it, roll "
                        "along it. Drag the gizmo at the goal to move it; rotate it about z to "
                        "set theta_f."
                    )
                )
            labels = {
                "x_f": "goal x_f",
                "y_f": "goal y_f",
                "theta_f": "goal theta_f",
                "max_speed": "speed limit (0 = none)",
                "k_line": "trough weight",
                "a": "dissipation a",
                "K_star": "K* (approach)",
                "K_theta": "heading stiffness K_theta",
                "a_turn": "a (turn)",
            }
            for name, label in labels.items():
                self._number(
                    fs,
                    label,
                    getattr(s.strategy, name),
                    name,
                    lambda v, n=name: st.set_strategy_param(n, v),
                    revert=self._request_sync,
                )
        else:
            o: OrientSettleSpec = s.strategy
            for name, label in (
                ("x_f", "goal x_f"),
                ("y_f", "goal y_f"),
                ("theta_f", "goal theta_f"),
                ("epsilon", "switch epsilon"),
            ):
                self._number(
                    fs,
                    label,
                    getattr(o, name),
                    name,
                    lambda v, n=name: st.set_strategy_param(n, v),
                    revert=self._request_sync,
                )
            self._gain_controls(fs, o.orient, "orient")
            self._gain_controls(fs, o.settle, "settle")
        # start pose
        fp = self._folder(self.tab_vehicle, "Start pose (also: click mode 'set start')")
        start = dict(s.start)
        for c in s.vehicle.coordinates:
            key = c if c in RANGES else "phi"
            self._number(
                fp,
                f"start {c}",
                start.get(c, 0.0),
                key,
                lambda v, c=c: st.set_start(**{c: v}),
                revert=self._request_sync,
            )
        # surface terms
        with self.tab_surface:
            add_kind = gui.add_dropdown(
                "New term", tuple(TERM_LABELS[k] for k in TERM_KINDS if k != "obstacle")
            )
            add = gui.add_button("Add term", icon=viser.Icon.PLUS)
        self._dynamic += [add_kind, add]

        @add.on_click
        def _(event) -> None:
            kind = next(k for k, v in TERM_LABELS.items() if v == add_kind.value)
            self._edit(event, lambda: st.add_term(kind))

        for term_id, term in terms:
            self._term_controls(term_id, term)
        self._rebuild_obstacles()

    def _gain_controls(self, folder, gains, phase: str | None) -> None:
        st, gui = self.state, self.server.gui
        tag = f" ({phase})" if phase else ""
        self.gain_sliders[(phase, "K_star")] = self._number(
            folder,
            f"K*{tag}",
            gains.K_star,
            "K_star",
            lambda v: st.set_gain("K_star", v, phase),
            revert=self._request_sync,
            slider=True,
        )
        self.gain_sliders[(phase, "a")] = self._number(
            folder,
            f"a{tag}",
            gains.a,
            "a",
            lambda v: st.set_gain("a", v, phase),
            revert=self._request_sync,
            slider=True,
        )
        with folder:
            sat = gui.add_dropdown(
                f"saturation{tag}", ("componentwise", "norm"), initial_value=gains.saturation
            )

        @sat.on_update
        def _(event) -> None:
            self._edit(
                event, lambda: st.set_gain("saturation", sat.value, phase), self._request_sync
            )

    def _term_controls(self, term_id: int, term) -> None:
        st, gui = self.state, self.server.gui
        f = self._folder(self.tab_surface, f"#{term_id} {TERM_LABELS[term.kind]}")
        for name in (f.name for f in fields(term)):
            value = getattr(term, name)
            if name == "shape":
                with f:
                    h = gui.add_dropdown("shape", term.SHAPES, initial_value=value)
                h.on_update(
                    lambda e, h=h: self._edit(
                        e, lambda: st.update_term(term_id, shape=h.value), self._request_sync
                    )
                )
            elif name == "closed":
                with f:
                    h = gui.add_checkbox("closed loop", value)
                h.on_update(
                    lambda e, h=h: self._edit(
                        e, lambda: st.update_term(term_id, closed=h.value), self._request_sync
                    )
                )
            elif name == "waypoints":
                with f:
                    h = gui.add_text(
                        "waypoints x,y; x,y; ...", "; ".join(f"{a:g},{b:g}" for a, b in value)
                    )

                def on_wp(e, h=h):
                    def do():
                        try:
                            pts = [
                                tuple(float(v) for v in p.split(","))
                                for p in h.value.split(";")
                                if p.strip()
                            ]
                        except ValueError:
                            raise EditError(
                                f"waypoints {h.value!r}: write x,y pairs separated by ';'"
                            ) from None
                        if any(len(p) != 2 for p in pts):
                            raise EditError(f"waypoints {h.value!r}: each point needs exactly x,y")
                        st.update_term(term_id, waypoints=pts)

                    self._edit(e, do, self._request_sync)

                h.on_update(on_wp)
            else:
                key = "line_beta" if (term.kind == "line" and name == "beta") else name
                self._number(
                    f,
                    name,
                    value,
                    key,
                    lambda v, n=name: st.update_term(term_id, **{n: v}),
                    revert=self._request_sync,
                )
        with f:
            rm = gui.add_button("Remove term", icon=viser.Icon.TRASH, color="red")
        rm.on_click(lambda e: self._edit(e, lambda: st.remove_term(term_id)))

    LISTED = 40
    """Obstacles listed with a delete button (the rest are counted)."""

    def _build_obstacles_tab(self) -> None:
        st, gui = self.state, self.server.gui
        with self.tab_obstacles:
            self._obs_header = gui.add_markdown("")
            a = gui.add_number("new obstacle alpha", st.default_alpha, min=RANGES["alpha"][0],
                               max=RANGES["alpha"][1], step=0.1)  # fmt: skip
            b = gui.add_number("new obstacle beta", st.default_beta, min=RANGES["beta"][0],
                               max=RANGES["beta"][1], step=0.05)  # fmt: skip
            clear = gui.add_button("Clear all obstacles", icon=viser.Icon.TRASH, color="red")
            self._obs_selected_slot = gui.add_folder("Selected obstacle")
            lst = gui.add_folder("All obstacles (click to delete)")
            self._obs_more = gui.add_markdown("")
        self._obs_defaults = (a, b)
        self._obs_list = lst
        self._obs_buttons: dict[int, tuple] = {}  # id -> (button, label)
        self._obs_selected_key = None
        self._obs_selected_widgets: list = []
        a.on_update(lambda e: self._edit(e, lambda: st.set_obstacle_defaults(alpha=a.value),
                                         self._request_sync))  # fmt: skip
        b.on_update(lambda e: self._edit(e, lambda: st.set_obstacle_defaults(beta=b.value),
                                         self._request_sync))  # fmt: skip
        clear.on_click(lambda e: self._edit(e, st.clear_obstacles))

    def _rebuild_obstacles(self) -> None:
        """Bring the Obstacles tab up to date, touching only what changed (a click adds one)."""
        st, gui = self.state, self.server.gui
        obstacles = st.obstacles()
        ids = [i for i, _ in obstacles]
        if self.selected_obstacle not in ids:
            self.selected_obstacle = ids[-1] if ids else None
        header = (f"**{len(obstacles)} obstacles.** Click the surface to place one "
                  "(mode 'place obstacle' on the Run tab).")  # fmt: skip
        if self._obs_header.content != header:
            self._obs_header.content = header
        for h, v in zip(self._obs_defaults, (st.default_alpha, st.default_beta), strict=True):
            if h.value != v:
                self._set(h, v)
        # the selected obstacle's inputs: rebuilt when the selection or its values change
        sel = dict(obstacles).get(self.selected_obstacle)
        key = (self.selected_obstacle, sel)
        if key != self._obs_selected_key:
            for h in self._obs_selected_widgets:
                h.remove()
            self._obs_selected_widgets = []
            self._obs_selected_key = key
            if sel is not None:
                with self._obs_selected_slot:
                    f = gui.add_folder(f"obstacle #{self.selected_obstacle}")
                self._obs_selected_widgets.append(f)
                oid = self.selected_obstacle
                for name in ("x_o", "y_o", "alpha", "beta"):
                    self._number(f, name, getattr(sel, name), name,
                                 lambda v, n=name: st.update_term(oid, **{n: v}),
                                 revert=self._request_sync)  # fmt: skip
        # the list: buttons added and removed by id, relabelled when an obstacle changes
        shown = obstacles[: self.LISTED]
        want = {oid: f"✕ #{oid} at ({o.x_o:.2f}, {o.y_o:.2f}) a={o.alpha:g} b={o.beta:g}"
                for oid, o in shown}  # fmt: skip
        for oid in [i for i in self._obs_buttons if i not in want]:
            self._obs_buttons.pop(oid)[0].remove()
        for oid, label in want.items():
            have = self._obs_buttons.get(oid)
            if have is None:
                with self._obs_list:
                    btn = gui.add_button(label)
                btn.on_click(lambda e, oid=oid: self._edit(e, lambda: st.remove_obstacle(oid)))
                self._obs_buttons[oid] = (btn, label)
            elif have[1] != label:
                have[0].label = label
                self._obs_buttons[oid] = (have[0], label)
        more = (f"... and {len(obstacles) - self.LISTED} more (remove by clicking them)"
                if len(obstacles) > self.LISTED else "")  # fmt: skip
        if self._obs_more.content != more:
            self._obs_more.content = more

    def _request_sync(self) -> None:
        """After a refused edit: rebuild the inputs from the state (on the render thread)."""
        self._seen = (-1, self._seen[1], self._seen[2])

    def _draw_drawing(self) -> None:
        n = len(self.drawing)
        self.path_info.content = f"{n} points drawn" + (
            "; finish to make them a smooth path" if n >= 2 else ""
        )
        if n:
            st = self.state
            P = np.array(self.drawing)
            z = st.display_z(st.display_surface().value(P[:, 0], P[:, 1])) + 0.3
            self.drawn_points.points = np.column_stack([P, z]).astype(np.float32)
        self.drawn_points.visible = n > 0

    def _on_goal_drag(self, event) -> None:
        if self._syncing():
            return
        h = self.goal_pose
        w, x, y, z = h.wxyz
        # heading: where the gizmo's x axis points, projected on the plane
        hx, hy = 1 - 2 * (y * y + z * z), 2 * (x * y + w * z)
        theta = math.atan2(hy, hx)
        px, py = float(h.position[0]), float(h.position[1])
        self._edit(event, lambda: self.state.set_goal_pose(px, py, theta), self._request_sync)
        self._seen = (self._seen[0], -1, self._seen[2])  # redraw markers and the gizmo

    # -- clicks ----------------------------------------------------------------------------------
    def hit_point(self, origin, direction):
        st = self.state
        with st.lock:
            zs = st.z_scale
            return st.heightfield.intersect_ray(origin, direction, zs, -zs * st.v_ref)

    def _on_click(self, event) -> None:
        mode = self.click_mode.value
        if mode == "nothing":
            return
        hit = self.hit_point(np.asarray(event.ray_origin), np.asarray(event.ray_direction))
        if hit is None:
            self._notify(
                event.client,
                "Missed the surface",
                "That click did not hit the surface (sky or beyond its edge); nothing changed.",
            )
            return
        x, y = float(hit[0]), float(hit[1])
        st = self.state
        if mode == "place obstacle":
            self._edit(event, lambda: st.add_obstacle(x, y))
        elif mode == "draw path":
            if len(self.drawing) >= 500:
                self._notify(event.client, "Path too long", "at most 500 waypoints")
                return
            self.drawing.append((x, y))
            self._draw_drawing()
        elif mode in ("remove obstacle", "select obstacle"):
            oid = st.nearest_obstacle(x, y)
            if oid is None:
                self._notify(
                    event.client,
                    "No obstacle there",
                    f"No obstacle near ({x:.2f}, {y:.2f}).",
                    error=False,
                )
            elif mode == "remove obstacle":
                self._edit(event, lambda: st.remove_obstacle(oid))
            else:
                self.selected_obstacle = oid
                self._seen = (self._seen[0], -1, self._seen[2])
        elif mode == "set start":
            self._edit(event, lambda: st.set_start(x=x, y=y))
        elif mode == "set goal":
            strategy = st.scenario.strategy
            self._edit(event, lambda: st.set_goal_pose(x, y, getattr(strategy, "theta_f", 0.0)))
            self._seen = (self._seen[0], -1, self._seen[2])

    # -- rendering -------------------------------------------------------------------------------
    def render(self) -> None:
        st = self.state
        surface = st.surface_version
        mesh_key = (surface, self._colour_version)
        if mesh_key != self._mesh_key:  # the mesh first: what a click is waiting to see
            self.mesh.glb_data = self._surface_glb()
            self.mesh_handed = time.perf_counter()
            self._mesh_key = mesh_key
            self._place_grid()
        snap = self.state.snapshot()
        structure, obstacles, _ = snap.versions
        if structure != self._seen[0]:
            self._rebuild_dynamic()
            self._sync_run_controls()
            self._ensure_model()
        elif obstacles != self._seen[1]:
            self._rebuild_obstacles()
        if st.grid is not self._camera_grid:
            self._aim_cameras(move_clients=self._camera_grid is not None)
        if obstacles != self._seen[1] or surface != self._seen[2]:
            self._draw_markers()
        self._seen = (structure, obstacles, surface)  # the mesh shown is of `surface`
        self._ensure_model()
        with self.server.atomic():
            self._draw_vehicle(snap)
            self._draw_fleet()
        self._draw_status(snap)
        if self._frame % 4 == 0:
            self._draw_plots()
        self._frame += 1

    def _sync_run_controls(self) -> None:
        st = self.state
        self._set(self.speed, st.speed)
        self._set(self.exaggeration, st.exaggeration)
        if st.scenario.name in BUILTINS:
            self._set(self.builtin, st.scenario.name)

    def _draw_markers(self) -> None:
        st = self.state
        with st.lock:
            obs = st.obstacles()
            goal = st.scenario.goal()
            start = dict(st.scenario.start)
            V = st.heightfield.V
            hf = st.heightfield
            strategy = st.scenario.strategy
            switch_points = list(st.stepper.switch_points)

        def on_mesh(x, y):  # the mesh's own heights: what a marker sits on
            return st.display_z(hf.sample(x, y, V))

        if obs:
            xy = np.array([(o.x_o, o.y_o) for _, o in obs])
            z = on_mesh(xy[:, 0], xy[:, 1]) + 0.3
            pts = np.column_stack([xy, z]).astype(np.float32)
            colors = np.tile(np.array([[220, 30, 30]], np.uint8), (len(obs), 1))
            for k, (i, _) in enumerate(obs):
                if i == self.selected_obstacle:
                    colors[k] = (255, 160, 0)
            self.obstacle_points.points = pts
            self.obstacle_points.colors = colors
            self.obstacle_points.visible = True
        else:
            self.obstacle_points.visible = False
        if goal is not None:
            self.goal.position = (
                goal[0],
                goal[1],
                float(on_mesh(*goal)) + 0.35,
            )
            self.goal.visible = True
        else:
            self.goal.visible = False
        sx, sy = start.get("x", 0.0), start.get("y", 0.0)
        self.start_marker.position = (sx, sy, float(on_mesh(sx, sy)) + 0.2)
        # the goal pose gizmo (drag to move, rotate about z to set theta_f)
        has_pose = hasattr(strategy, "x_f")
        self.goal_pose.visible = has_pose
        if has_pose:
            z = float(on_mesh(strategy.x_f, strategy.y_f)) + 0.05
            th = getattr(strategy, "theta_f", 0.0)
            self._local.syncing = True
            try:
                self.goal_pose.position = (strategy.x_f, strategy.y_f, z)
                self.goal_pose.wxyz = (math.cos(th / 2), 0.0, 0.0, math.sin(th / 2))
            finally:
                self._local.syncing = False
        # switching events: markers on the trail
        if switch_points:
            P = np.array(switch_points, dtype=float)
            z = on_mesh(P[:, 0], P[:, 1]) + 0.4
            self.switch_markers.points = np.column_stack([P, z]).astype(np.float32)
            self.switch_markers.visible = True
        else:
            self.switch_markers.visible = False

    def _draw_vehicle(self, snap) -> None:
        st = self.state
        n = st.scenario.vehicle.n
        q = snap.y[:n]
        x, y, th = float(q[0]), float(q[1]), float(q[2])
        rho = self._disk_rho
        with st.lock:
            surface = st.stepper.controller.surface
            zs, v_ref = st.z_scale, st.v_ref
            trail_z = (
                st.heightfield.sample(snap.trail[:, 0], snap.trail[:, 1])
                if len(snap.trail) and self._frame % 2 == 0
                else np.zeros(0)
            )
        zc = zs * (float(surface.value(x, y)) - v_ref)
        if n == 5 and isinstance(self._model, TwoWheeledRobot):
            self._pose(self.robot, self._wheels, self._model, q, zc)
        else:
            self._pose(self.disk, None, st.scenario.vehicle, q, zc)
        # trail: oldest to newest, padded with the oldest point
        m = self.state.trail.size
        # the trail (600 segments, ~14 kB a message) at half the frame rate: it grows slowly,
        # and every message goes to every browser
        if len(snap.trail) >= 2 and self._frame % 2 == 0:
            P = np.column_stack([snap.trail, zs * (trail_z - v_ref) + 0.05]).astype(np.float32)
            if len(P) < m:
                P = np.concatenate([np.repeat(P[:1], m - len(P), axis=0), P])
            self.trail.points = np.stack([P[:-1], P[1:]], axis=1)
        # overlays: force, heading, X1 (planar part), [X1, X2] direction
        base = np.array([x, y, zc + 0.15])
        gx, gy = snap.V_grad
        arrows, colors = [], []
        if self.show_force.value:
            f = np.array([-gx, -gy, 0.0])
            norm = np.linalg.norm(f)
            f = f / norm * min(3.0, 1.0 + norm) if norm > 1e-9 else f
            arrows.append((base, base + f))
            colors.append((200, 30, 200))
        if self.show_heading.value:
            h = np.array([math.cos(th), math.sin(th), 0.0]) * 2.0 * rho
            up = np.array([0.0, 0.0, 2.2 * rho])
            arrows.append((base + up, base + up + h))
            colors.append((30, 120, 250))
        fields_on = self.show_fields.value
        if fields_on:
            X1 = np.array([rho * math.cos(th), rho * math.sin(th), 0.0]) * 1.5
            lift = np.array([0.0, 0.0, 0.1])
            arrows.append((base + lift, base + lift + X1))
            colors.append((250, 140, 0))
        while len(arrows) < 4:
            arrows.append((base, base))
            colors.append((0, 0, 0))
        self.overlays.points = np.array(arrows, dtype=np.float32)
        self.overlays.colors = np.array(colors, dtype=np.uint8)
        # X2 = ∂θ: an arc about the vertical axis over the disk
        self.spin_arc.visible = fields_on
        self.labels["X1"].visible = fields_on
        self.labels["X2"].visible = fields_on
        if fields_on:
            ang = th + np.linspace(0.3, 1.7 * math.pi, 12)
            c = np.array([x, y, zc + 2.6 * rho])
            self.spin_arc.points = np.column_stack(
                [c[0] + 1.3 * rho * np.cos(ang), c[1] + 1.3 * rho * np.sin(ang), np.full(12, c[2])]
            )
            tip = base + [0, 0, 0.1] + np.array([math.cos(th), math.sin(th), 0]) * 1.6 * rho
            self.labels["X1"].position = tuple(tip)
            self.labels["X2"].position = (c[0], c[1], c[2] + 0.3)

    def _draw_fleet(self) -> None:
        """The other vehicles (their own disks, goals as small flags) and the movers' keep-out
        disks, at their positions now; built when the scenario's set of them changes."""
        st, scene = self.state, self.server.scene
        with st.lock:
            fleet, s = st.fleet, st.scenario
            others = [o.y.copy() for o in fleet.steppers[1:]] if fleet else []
            movers = fleet.mover_centres() if fleet else np.zeros((0, 2))
            V, hf = st.heightfield.V, st.heightfield
        key = (len(others), s.movers, s.others, s.vehicle)
        if key != getattr(self, "_fleet_key", None):
            for h in getattr(self, "_fleet_nodes", []):
                h.remove()
            nodes, others_drawn, movers_drawn = [], [], []
            rho = s.vehicle.rho
            robot = isinstance(s.vehicle, TwoWheeledRobot)
            for k, o in enumerate(s.others):
                if robot:
                    frame, wheels = self._add_robot(f"/others/{k}", s.vehicle, (110, 110, 120))
                else:
                    frame, wheels = self._add_wheel(f"/others/{k}", rho, 0.3 * rho), None
                goal = o.waypoints[-1] if o.waypoints else (o.x_f, o.y_f)  # a path: its end
                flag = scene.add_icosphere(f"/others_goal/{k}", radius=0.25, color=(40, 160, 240),
                                           position=(*goal, 0.0))  # fmt: skip
                nodes += [frame, flag]
                others_drawn.append((frame, wheels, flag, goal))
            for k, m in enumerate(s.movers):
                h = scene.add_cylinder(f"/movers/{k}", radius=m.radius, height=0.6,
                                       color=(220, 40, 40), opacity=0.55)  # fmt: skip
                nodes.append(h)
                movers_drawn.append(h)
            # published whole, once built (other threads read them)
            self._fleet_nodes, self._others, self._movers = nodes, others_drawn, movers_drawn
            self._fleet_key = key
        if not others and not len(movers):
            return

        def z_at(x, y):
            return float(st.display_z(hf.sample(x, y, V)))

        for (frame, wheels, flag, (gx, gy)), y in zip(self._others, others, strict=True):
            self._pose(frame, wheels, s.vehicle, y, z_at(y[0], y[1]))
            flag.position = (gx, gy, z_at(gx, gy) + 0.3)
        for h, (x, y) in zip(self._movers, movers, strict=True):
            h.position = (float(x), float(y), z_at(x, y) + 0.3)

    def _draw_status(self, snap) -> None:
        n = self.state.scenario.vehicle.n
        q = snap.y[:n]
        self.play.label = "Pause" if snap.playing else "Play"
        self.play.icon = viser.Icon.PLAYER_PAUSE if snap.playing else viser.Icon.PLAYER_PLAY
        speed = (
            f"speed {snap.speed_actual:.2f}x (requested {snap.speed_requested:.2f}x)"
            if snap.playing
            else "paused"
        )
        text = (
            f"**t = {snap.t:.2f} s** · phase *{snap.phase}* · {speed}  \n"
            f"x = {q[0]:.3f}, y = {q[1]:.3f}, theta = {q[2]:.3f}  \n{snap.status}"
        )
        if self.status.content != text:
            self.status.content = text
        basin = self.state.basin_status + (
            ""
            if self.state.basin_current or self.state.basin is None
            else "  \n*(the scenario changed since this map)*"
        )
        if self.basin_info.content != basin:
            self.basin_info.content = basin

    def _draw_plots(self) -> None:
        rows = self.state.history.rows()
        if len(rows) < 2:
            return
        t = rows[:, 0]
        self.plot_state.data = (t, rows[:, 1], rows[:, 2], rows[:, 3], rows[:, 4])
        self.plot_tau.data = (t, rows[:, 5], rows[:, 6])
        self.plot_energy.data = (t, rows[:, 7], rows[:, 8])

    # -- the loop --------------------------------------------------------------------------------
    def run(self, stop: threading.Event, fps: float = 50.0) -> None:
        """Advance the simulation and draw, paced so that viser's send thread is never starved."""
        period = 1.0 / fps
        last = time.perf_counter()
        prev_frame = None
        while not stop.is_set():
            now = time.perf_counter()
            self.state.advance(min(now - last, 0.25))
            last = now
            try:
                self.render()
            except Exception as exc:
                self.state.status = f"display error: {exc}"
            end = time.perf_counter()
            if prev_frame is not None:
                self.frame_intervals.append([end - prev_frame])
            prev_frame = end
            stop.wait(max(0.004, period - (end - now)))


def _step_for(lo: float, hi: float) -> float:
    span = hi - lo
    return 10 ** math.floor(math.log10(span / 1000)) if span > 0 else 0.01


__all__ = ["CLICK_MODES", "Viewer", "load", "scenarios_folder"]
