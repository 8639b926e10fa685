"""The viser front end: the scene, the panels, the clicks; it reads the live state and asks it
for every change."""
