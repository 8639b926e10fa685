"""Property-based fuzz of the scenario loader: only its own one-line error ever escapes."""

from __future__ import annotations

import math
import re

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from app.scenario import Scenario, ScenarioError, from_dict, loads, to_dict
from app.scenario.builtins import BUILTINS

KEYS = [
    "name",
    "description",
    "duration",
    "vehicle",
    "start",
    "strategy",
    "surface",
    "kind",
    "m",
    "rho",
    "J_spin",
    "J_roll",
    "I_body",
    "d",
    "x",
    "y",
    "theta",
    "phi",
    "thetadot",
    "phidot",
    "K_star",
    "a",
    "saturation",
    "orient",
    "settle",
    "epsilon",
    "x_f",
    "y_f",
    "theta_f",
    "x_o",
    "y_o",
    "alpha",
    "beta",
    "weight",
    "shape",
    "waypoints",
    "closed",
    "c",
    "gamma",
    "radius",
    "width",
    "strength",
    "max_slope",
    "max_speed",
    "disk",
    "robot",
    "park",
    "descent",
    "orient-settle",
    "obstacle",
    "goal",
    "line",
    "curve",
    "bookmarks",
    "title",
    "t",
    "camera",
    "zzz",
]
scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**30), 10**30),
    st.sampled_from([0, -1, 1e308, -1e308, 5e-324, float("nan"), float("inf")]),
    st.text(max_size=8),
    st.sampled_from(KEYS),
    st.booleans(),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(st.sampled_from(KEYS) | st.text(max_size=5), inner, max_size=5),
    ),
    max_leaves=25,
)

# "field: ..." or "field = value: ..." with the field as a path (a.b[0], or a['odd key'])
FIELD_MESSAGE = re.compile(r"^(the document|not valid TOML|(\[|[A-Za-z_]).*?: .)")


def mutate(doc: dict, path: list, value):
    """Replace one entry deep inside a valid document (so most fuzz gets past the top level)."""
    node = doc
    for key in path[:-1]:
        if isinstance(node, dict) and key in node:
            node = node[key]
        elif isinstance(node, list) and isinstance(key, int) and -len(node) <= key < len(node):
            node = node[key]
        else:
            return doc
    if isinstance(node, dict):
        node[path[-1]] = value
    elif isinstance(node, list) and node:
        node[0] = value
    return doc


def check(doc) -> None:
    try:
        s = from_dict(doc)
    except ScenarioError as exc:
        msg = str(exc)
        assert "\n" not in msg and FIELD_MESSAGE.match(msg), msg
        return
    assert isinstance(s, Scenario)
    for t in s.terms:  # whatever loads is fully valid
        for v in vars(t).values():
            if isinstance(v, float):
                assert math.isfinite(v)


@settings(max_examples=5000, deadline=None, suppress_health_check=list(HealthCheck))
@given(values)
def test_arbitrary_documents(doc):
    check(doc if isinstance(doc, dict) else {"vehicle": doc})


@settings(max_examples=5000, deadline=None, suppress_health_check=list(HealthCheck))
@given(
    st.sampled_from(sorted(BUILTINS)),
    st.lists(st.sampled_from(KEYS) | st.integers(0, 3), min_size=1, max_size=4),
    values,
)
def test_valid_documents_with_one_bad_entry(name, path, value):
    doc = to_dict(BUILTINS[name])
    doc["bookmarks"] = [{"title": "a", "t": 1.0, "camera": [0.0, -20.0, 12.0, 0.0, 0.0, 0.0]}]
    check(mutate(doc, path, value))


@settings(max_examples=500, deadline=None)
@given(st.text(max_size=200))
def test_arbitrary_text(text):
    try:
        loads(text)
    except ScenarioError as exc:
        assert "\n" not in str(exc)
