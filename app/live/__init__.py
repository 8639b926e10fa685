"""The live app without viser: the state, the simulation, the display, autosave, the jobs."""
