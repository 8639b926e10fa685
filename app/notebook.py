"""A small API for notebooks and scripts: simulate a scenario, get its arrays, show its replay.

    from app.notebook import simulate
    run = simulate("demo", t_end=30)   # a built-in name, a scenario file, or a Scenario
    run.t, run.q, run.qdot, run.tau    # arrays, sampled every sample_dt
    run.table                          # a pandas DataFrame if pandas is installed, else a dict
    run.show()                         # the app's 3D view, replayed inline (viser's serializer)

    from dynamics.controller import Controller   # the controller alone, for any plant
    ctl = Controller(resolve("park"))            # tau = ctl(t, q, qdot), its phase kept

The arrays come from the accurate integrator, as ``virtual-surfaces simulate`` (the same columns);
``show()`` records the same scenario in the app's live loop and embeds viser's own replay (in
Jupyter an inline frame; in a script it opens a browser tab).
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.recording import scene_recording
from app.scenario.builtins import resolve
from app.scenario.model import Scenario
from dynamics import mujoco_plant
from dynamics.controller import Controller
from dynamics.simulate import simulate as integrate


@dataclass(frozen=True)
class Run:
    """One simulated run of a scenario: samples of the state and the torques."""

    scenario: Scenario
    t: NDArray
    q: NDArray
    qdot: NDArray
    tau: NDArray
    columns: tuple[str, ...]
    """t, the coordinates, their rates, the torques (the columns of ``simulate``'s CSV)."""
    switches: tuple[tuple[float, str], ...] = ()

    @property
    def table(self) -> Any:
        """The samples as a pandas DataFrame (if pandas is installed), else a dict of arrays."""
        data = np.column_stack([self.t, self.q, self.qdot, self.tau])
        if importlib.util.find_spec("pandas") is None:
            return {c: data[:, k] for k, c in enumerate(self.columns)}
        pandas = importlib.import_module("pandas")
        return pandas.DataFrame(data, columns=list(self.columns))

    def show(self, height: int = 420, fps: float = 25.0) -> None:
        """Replay the run as the app's 3D view shows it (inline in Jupyter)."""
        serializer = scene_recording(self.scenario, float(self.t[-1]), fps=fps)
        serializer.show(height=height)


def simulate(
    scenario: str | Scenario, t_end: float = 20.0, sample_dt: float = 0.01, plant: str = "ours"
) -> Run:
    """Simulate ``scenario`` (a built-in name, a file, or a :class:`Scenario`) to ``t_end``.

    ``plant="ours"``: our equations, by the accurate integrator. ``plant="mujoco"``: the
    scenario's :class:`dynamics.controller.Controller` run on a MuJoCo model of its vehicle
    (:mod:`dynamics.mujoco_plant`; the mujoco extra), shown the state every 1 ms step."""
    s = resolve(scenario) if isinstance(scenario, str) else scenario
    if not (0 < t_end <= 1e4 and 0 < sample_dt <= t_end):
        raise ValueError(
            f"t_end = {t_end!r}, sample_dt = {sample_dt!r}: need 0 < sample_dt <= t_end <= 10000"
        )
    if plant == "mujoco":
        control = Controller(s)
        tr = mujoco_plant.run(
            mujoco_plant.MujocoPlant(s.vehicle, s.initial_state()),
            control,
            t_end,
            sample_dt=sample_dt,
        )
    elif plant == "ours":
        tr = integrate(s.vehicle, s.strategy_object(), s.initial_state(), t_end, sample_dt)
    else:
        raise ValueError(f"plant = {plant!r}: must be 'ours' or 'mujoco'")
    return Run(
        s,
        tr.t,
        tr.q,
        tr.qdot,
        tr.tau,
        tuple(tr.header()),
        tuple((float(t), n) for t, n in tr.switches),
    )
