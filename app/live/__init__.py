"""The live app without viser: the state, the simulation, the display, autosave; and the server."""
