"""One table of fields: the loader, the live state's edits and the GUI enforce the same ranges."""

from __future__ import annotations

import math
from dataclasses import fields, replace

import pytest

from app.live.state import AppState, EditError
from app.scenario import OrientSettleSpec, ParkSpec, ScenarioError, loads, to_dict
from app.scenario.builtins import BUILTINS
from app.scenario.fields import FIELDS, TERMS, Field, field
from app.scenario.toml import as_saved, dump_doc, dumps

# (scenario, a path into its document, the owner and name of the field, how the state edits it)
line = BUILTINS["line"]
demo = BUILTINS["demo"]
park = replace(line, strategy=ParkSpec(1.0, 2.0, 0.5))
orient = replace(line, strategy=OrientSettleSpec())
CASES = [
    *((line, ("vehicle", n), "disk", n, lambda st, v, n=n: st.set_vehicle_param(n, v))
      for n in ("m", "rho", "J_spin", "J_roll")),
    *((line, ("start", n), "start", n, lambda st, v, n=n: st.set_start(**{n: v}))
      for n in ("x", "y", "theta", "phi")),
    (line, ("strategy", "K_star"), "descent", "K_star", lambda st, v: st.set_gain("K_star", v)),
    (line, ("strategy", "a"), "descent", "a", lambda st, v: st.set_gain("a", v)),
    *((park, ("strategy", n), "park", n, lambda st, v, n=n: st.set_strategy_param(n, v))
      for n in ("x_f", "theta_f", "max_speed", "k_line", "a", "K_star", "K_theta", "a_turn")),
    (orient, ("strategy", "epsilon"), "orient-settle", "epsilon",
     lambda st, v: st.set_strategy_param("epsilon", v)),
    (orient, ("strategy", "orient", "K_star"), "orient-settle", "K_star",
     lambda st, v: st.set_gain("K_star", v, "orient")),
    *((demo, ("surface", 3, n), "obstacle", n,
       lambda st, v, n=n: st.update_term(st.term_ids[3], **{n: v}))
      for n in ("x_o", "y_o", "alpha", "beta", "weight")),
    *((line, ("surface", 1, n), "drive", n,
       lambda st, v, n=n: st.update_term(st.term_ids[1], **{n: v}))
      for n in ("c", "gamma", "weight")),
]  # fmt: skip


def with_value(s, path, value) -> str:
    """The scenario's file with the value at ``path`` replaced."""
    doc = to_dict(s)
    node = doc
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return dump_doc(doc)


@pytest.mark.parametrize("s, path, owner, name, edit", CASES)
def test_loader_and_state_refuse_and_accept_the_same_values(s, path, owner, name, edit):
    spec = field(owner, name)
    assert loads(with_value(s, path, _get(s, path))) == as_saved(s)  # the writer agrees
    tiny = (0.5 * spec.least,) if spec.least > 0 else ()  # a cap's 0 is none, not a tiny cap
    for inside in (spec.low, spec.high):
        loads(with_value(s, path, inside))  # a file may hold it ...
        st = AppState(s, resolution=32)
        edit(st, inside)  # ... and so may the GUI
    for outside in (
        spec.low - 1.0 - abs(spec.low),
        spec.high + 1.0 + abs(spec.high),
        math.nan,
        *tiny,
    ):
        with pytest.raises(ScenarioError) as from_file:
            loads(with_value(s, path, outside))
        st = AppState(s, resolution=32)
        with pytest.raises(EditError) as from_gui:
            edit(st, outside)
        allowed = f"must be {spec.allowed}"
        assert allowed in str(from_file.value) and allowed in str(from_gui.value)
        assert "\n" not in str(from_file.value)


def _get(s, path):
    node = to_dict(s)
    for key in path:
        node = node[key]
    return node


def test_every_number_field_has_a_finite_physical_range():
    for key, spec in FIELDS.items():
        if spec.widget in ("number", "slider") and not spec.choices:
            assert math.isfinite(spec.low) and math.isfinite(spec.high), key
            assert spec.low < spec.high, key
    for name in ("m", "rho", "J_spin", "J_roll", "I_body", "d"):  # inertias and lengths > 0
        assert FIELDS[name].low > 0


def test_a_file_with_a_value_the_gui_cannot_show_is_refused_in_one_line():
    text = dumps(BUILTINS["line"]).replace("m = 1.0", "m = 1000000.0", 1)
    with pytest.raises(ScenarioError, match=r"^vehicle\.m = 1000000\.0: must be a number in"):
        loads(text)


def test_refusals_name_the_field_and_are_cut_short():
    spec = Field("x", 0.0, 1.0)
    with pytest.raises(ValueError) as err:
        spec.parse("z" * 100_000, "surface[0].x")
    assert len(str(err.value)) < 300 and str(err.value).startswith("surface[0].x = 'zzz")


@pytest.mark.parametrize("value", [True, None, "1", [1.0], {"a": 1}, 10**400, math.inf])
def test_wrong_types_and_huge_integers_are_refused(value):
    with pytest.raises(ValueError, match="must be a number in"):
        FIELDS["m"].parse(value, "m")


def test_every_term_field_is_read_from_the_table():
    for kind, cls in TERMS.items():
        for f in fields(cls):
            assert isinstance(field(kind, f.name), Field)


def test_the_gui_inputs_take_their_ranges_from_the_table():
    from app.server import start

    app = start(BUILTINS["line"], port=0, resolution=64, wait_for_browser=False)
    try:
        sliders = app.viewer.vehicle_panel.gain_sliders
        k = sliders[(None, "K_star")]
        assert (k.min, k.max) == (FIELDS["K_star"].low, FIELDS["K_star"].high)
        speed = app.viewer.run_panel.speed
        assert (speed.min, speed.max) == (FIELDS["speed"].low, FIELDS["speed"].high)
    finally:
        app.stop()


def test_number_inputs_show_values_to_their_step_and_noise_as_zero():
    from app.viewer.binding import shown_value

    assert shown_value(6.123233995736766e-16, 0.01) == 0.0
    assert shown_value(1.0471975511965976, 0.01) == 1.0472
    assert shown_value(-3.14159, 1.0) == -3.14
    assert shown_value(250.0, 10.0) == 250.0


def test_a_line_troughs_point_is_not_called_a_goal():
    from app.scenario.fields import field

    assert field("line", "x_f").label == "point x_f" and field("line", "y_f").unit == "m"
    assert field("goal", "x_f").label == "goal x_f"
