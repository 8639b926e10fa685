"""Scenarios: what they are (:mod:`.model`), the table of their fields (:mod:`.fields`), their
files (:mod:`.toml`), how they become :mod:`dynamics` objects (:mod:`.build`), and the built-ins
(:mod:`.builtins`)."""

from app.scenario.model import (
    DescentSpec,
    FollowSpec,
    NavigateSpec,
    OrientSettleSpec,
    OtherSpec,
    ParkSpec,
    Scenario,
    ScenarioError,
    StrategySpec,
)
from app.scenario.toml import decode, dumps, from_dict, load, loads, save, to_dict

__all__ = [
    "DescentSpec",
    "FollowSpec",
    "NavigateSpec",
    "OrientSettleSpec",
    "OtherSpec",
    "ParkSpec",
    "Scenario",
    "ScenarioError",
    "StrategySpec",
    "decode",
    "dumps",
    "from_dict",
    "load",
    "loads",
    "save",
    "to_dict",
]
