"""Virtual surfaces V*(x, y): terms, their sum, height fields and meshes (report section 6.5).

Pure math on the plane (numpy, scipy, trimesh); nothing here knows about vehicles.
"""

from surfaces.heightfield import Grid, HeightField
from surfaces.surface import Surface
from surfaces.terms import (
    TERM_KINDS,
    BarrierObstacle,
    CurveDrive,
    CurveTrough,
    Drive,
    GaussianObstacle,
    GoalBowl,
    LineTrough,
    PathTrough,
)

__all__ = [
    "TERM_KINDS",
    "BarrierObstacle",
    "CurveDrive",
    "CurveTrough",
    "Drive",
    "GaussianObstacle",
    "GoalBowl",
    "Grid",
    "HeightField",
    "LineTrough",
    "PathTrough",
    "Surface",
]
