"""The robot in the app, and basin maps shown on the surface (a real viser server, port 0)."""

from __future__ import annotations

import numpy as np
import pytest

from app.scenario.builtins import BUILTINS
from app.scenario.guide import controllability_text
from app.server import start
from dynamics.vehicles import RollingDisk, TwoWheeledRobot
from tests.conftest import wait_for as _wait_for


@pytest.fixture
def app(tmp_path):
    a = start(BUILTINS["line"], port=0, resolution=64, save_dir=tmp_path, wait_for_browser=False)
    yield a
    a.stop()


def wait_for(cond, timeout=10.0):
    return _wait_for(cond, timeout)


def test_controllability_readout_says_what_the_check_found():
    robot = controllability_text(TwoWheeledRobot(rho=0.5, d=2.0, J_roll=0.2, I_body=2.0))
    assert "rank 4 of dim Q = 5" in robot and "ERRATA" in robot
    assert "psi_R" in robot and "0.25" in robot  # θ − (ρ/d)(ψ_R − ψ_L) with ρ/d = 1/4
    disk = controllability_text(RollingDisk())
    assert "rank 4 of dim Q = 4" in disk and "controllable" in disk


def test_robot_is_selectable_and_drawn_with_turning_wheels(app):
    v, st = app.viewer, app.state
    st.set_vehicle_kind("robot")
    assert wait_for(lambda: v.vehicle.vehicle == st.scenario.vehicle)
    assert isinstance(st.scenario.vehicle, TwoWheeledRobot) and set(v.vehicle.wheels) == {"R", "L"}
    assert wait_for(lambda: "rank 4 of dim Q = 5" in v.vehicle_panel.controllability.content)
    w0 = np.array(v.vehicle.wheels["R"].wxyz)
    p0 = np.array(v.vehicle.frame.position)
    assert wait_for(lambda: np.linalg.norm(np.array(v.vehicle.frame.position) - p0) > 0.05)
    assert not np.allclose(
        np.array(v.vehicle.wheels["R"].wxyz), w0
    )  # the wheel turned as it rolled
    assert np.all(np.isfinite(st.stepper.y))
    st.set_vehicle_kind("disk")
    assert wait_for(lambda: v.vehicle.vehicle == st.scenario.vehicle and not v.vehicle.wheels)


def test_basin_map_colours_the_surface(app):
    v, st = app.viewer, app.state
    st.start_basins(10, 3.0)
    assert wait_for(lambda: st.basin is not None, timeout=120)
    before = v.mesh.handle.glb_data
    v.basins_panel.colour_by.value = "basin: final distance"
    assert wait_for(lambda: v.mesh.handle.glb_data != before)
    after = v.mesh.handle.glb_data
    v.basins_panel.colour_by.value = "basin: time to reach"
    assert wait_for(lambda: v.mesh.handle.glb_data not in (before, after))
    assert wait_for(
        lambda: (
            "10 x 10" in v.basins_panel.info.content or "100 starts" in v.basins_panel.info.content
        )
    )


def test_cli_drives_a_scenario_with_the_robot(tmp_path):
    from app.cli import main

    out = tmp_path / "park.csv"
    args = ["simulate", "park", "--vehicle", "robot", "--t-end", "2", "--sample-dt", "1"]
    assert main([*args, "--out", str(out)]) == 0
    header = out.read_text().splitlines()[0].split(",")
    assert header[:6] == ["t", "x", "y", "theta", "psi_R", "psi_L"]
    assert header[-2:] == ["tau_R", "tau_L"]
    with pytest.raises(SystemExit):
        main(["simulate", "park", "--vehicle", "tricycle"])


def test_a_basin_map_is_taken_off_the_surface_once_the_scenario_moves_on(app):
    """Improvising, seen 1: park's map (time to reach) stayed painted on bowl after a load."""
    v, st = app.viewer, app.state
    st.load(BUILTINS["park"])
    st.start_basins(10, 3.0)
    assert wait_for(lambda: st.basin is not None and st.basin_current, timeout=120)
    plain_park = v.mesh.handle.glb_data
    v.basins_panel.colour_by.value = "basin: time to reach"
    assert wait_for(lambda: v.mesh.handle.glb_data != plain_park)
    assert st.mesh_source().basin is st.basin
    st.load(BUILTINS["bowl"])  # the scenario moves on
    assert st.mesh_source().basin is None and not st.basin_current
    from app.viewer.surface_mesh import surface_glb

    want = surface_glb(st.mesh_source(), "basin: time to reach")  # as V*: no map to show
    assert want == surface_glb(st.mesh_source(), "V*")
    assert wait_for(lambda: v.mesh.handle.glb_data == want), "the stale map is still drawn"
    assert wait_for(lambda: "changed since this map" in v.basins_panel.info.content)
    # a gain edit that leaves V* as it is takes the map off too
    st.load(BUILTINS["park"])
    st.start_basins(10, 3.0)
    assert wait_for(lambda: st.basin is not None and st.basin_current, timeout=120)
    assert wait_for(lambda: v.mesh.handle.glb_data != surface_glb(st.mesh_source(), "V*"))
    st.add_obstacle(3.0, 3.0)
    assert st.mesh_source().basin is None


def test_reset_takes_the_old_trail_off_the_screen(app):
    """Improvising, seen 9: the previous run's trail stayed drawn after Reset."""
    v, st = app.viewer, app.state
    st.set_playing(True)
    assert wait_for(lambda: len(st.sim.trail.rows()) > 20, timeout=30)
    assert wait_for(lambda: np.ptp(np.asarray(v.trail.points)[:, :, 0]) > 0.1)
    st.set_playing(False)
    st.reset()

    # every segment collapses to the vehicle at its start: nothing of the old run is drawn
    def collapsed():
        P = np.asarray(v.trail.points).reshape(-1, 3)
        return np.ptp(P[:, 0]) < 1e-6 and np.ptp(P[:, 1]) < 1e-6

    assert wait_for(collapsed)
    x0, y0 = st.scenario.initial_state()[:2]
    assert np.allclose(np.asarray(v.trail.points)[0, 0, :2], (x0, y0), atol=1e-4)


def test_the_live_basin_map_follows_every_edit_and_never_shows_an_old_one(app):
    """#24 live basins: with Live on, each edit is mapped again in the background; a map is
    on the surface only while it is for the scenario as it is."""
    v, st = app.viewer, app.state
    st.load(BUILTINS["park"])
    v.basins_panel.live.value = True  # as a browser would
    v.basins_panel.colour_by.value = "basin: time to reach"
    assert wait_for(lambda: st.live_basins.on, timeout=10)
    assert wait_for(lambda: st.basin is not None and st.basin_current, timeout=120)
    first = st.basin
    assert first.distance.shape[1:] == (50, 50) and "live" in st.basin_status
    edit = st.edit_version
    st.add_obstacle(-3.0, 2.0)  # a click's bump: the old map comes off at once
    assert st.edit_version > edit and st.mesh_source().basin is None
    assert wait_for(lambda: st.basin is not first and st.basin_current, timeout=120)
    assert st.basin_edit == st.edit_version and st.mesh_source().basin is st.basin
    # two edits in a row: only the last one's map is ever put on the surface
    st.add_obstacle(2.0, -2.0)
    st.add_obstacle(4.0, 1.0)
    final = st.edit_version
    assert wait_for(lambda: st.basin_current, timeout=120) and st.basin_edit == final
    assert v.basins_panel.go.disabled  # Compute waits while the map is live
    st.cancel_basins()  # Cancel switches it off
    assert wait_for(lambda: not v.basins_panel.live.value and not st.live_basins.on)
    assert len(st.live_basins.latency) >= 2


def test_adding_vehicles_up_to_the_cap_never_breaks_the_display(tmp_path):
    """Round 3, item 6: pressing *Add vehicle* again and again (within the cap of 50) ended in
    ``paused: display error: ValueError: zip() …``: a frame drew the snapshot's vehicles with
    the scenario's, one more by then."""
    import time

    from app.scenario.fields import MAX_VEHICLES as MAX_OTHERS

    a = start(BUILTINS["demo"], port=0, resolution=48, save_dir=tmp_path, wait_for_browser=False)
    try:
        st, v = a.state, a.viewer
        for _ in range(MAX_OTHERS):
            st.add_other()
            time.sleep(0.01)  # (a press every frame or so, as a person cannot)
        assert len(st.scenario.others) == MAX_OTHERS
        assert wait_for(lambda: len(v.fleet.others) == MAX_OTHERS, 20)  # all drawn, then
        time.sleep(0.5)
        assert v._last_fault == "" and st.playing, v._last_fault
    finally:
        a.stop()
