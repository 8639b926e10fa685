"""Scenario files in TOML: load, dump, save.

Loading is strict and all-or-nothing: an unknown key, a wrong type, a non-finite number or a
value outside its range in :mod:`app.scenario.fields` raises one :class:`ScenarioError` whose
message names the field, the value and what is allowed; nothing is half-loaded. Files are data:
nothing in them is evaluated. Saving writes numbers to 12 significant digits (|x| < 1e-12 as 0),
so that a file reads as a person would write it (``1.0471975512``, not ``6.123233995736766e-16``);
it loads back to a scenario equal to 12 digits, and saving that gives the same text.

Layout::

    name = "line"
    description = "PT-1: ..."
    duration = 40.0                # default run length in seconds

    [vehicle]                      # kind = "disk" | "robot", then its parameters
    kind = "disk"
    m = 1.0
                                   # a robot: m, rho, I_body, J_roll, d, or its parts
                                   # (chassis_mass, chassis_inertia, wheel_mass,
                                   # wheel_spin_inertia, wheel_diameter_inertia, rho, d)

    [start]                        # the configuration, and rates of the base variables
    x = -6.0
    theta = 1.0471975511965976

    [strategy]                     # kind = descent | orient-settle | park | follow | navigate
    kind = "descent"
    K_star = 6.0
    a = 2.0

    [[surface]]                    # one table per term; kind = goal, line, path, drive, ...
    kind = "path"
    shape = "line"

    [[others]]                     # more vehicles of the same kind (optional, any number)
    x = 8.0                        # start (x, y, theta) and a goal (x_f, y_f) ...
    y = 0.0
    x_f = -8.0
    y_f = 0.0                      # ... or waypoints = [[x, y], ...] to follow instead

    [[movers]]                     # keep-out disks that move (optional)
    x_o = 0.0                      # at (v_x, v_y) from (x_o, y_o), or along waypoints at speed
    y_o = -6.0
    v_y = 0.5
    radius = 1.5

    [separation]                   # the keep-out barrier around each vehicle (optional)
    radius = 2.5

    [[compare]]                    # ghost runs from the same start (optional, at most 4)
    label = "K* = 1"               # its name in the status line
    vehicle = "robot"              # another vehicle (optional) ...
    [compare.strategy]             # ... and/or another strategy (optional; as [strategy])
    kind = "descent"
    K_star = 1.0

    [[bookmarks]]                  # a lesson's steps (optional): a time of the run and a view
    title = "Before the bump"
    t = 12.5                       # the run from the start to t is the state it shows
    camera = [0, -20, 12, 0, 0, 0] # position x, y, z and look-at x, y, z (optional)

The file is long because its docstring shows the whole layout of a file, and reading and
writing, which must agree key for key, sit side by side.
"""

from __future__ import annotations

import json
import os
import tempfile
import tomllib
from collections.abc import Callable
from dataclasses import fields, is_dataclass
from pathlib import Path
from typing import Any

from app.paths import check_target
from app.scenario.fields import (
    MAX_BOOKMARKS,
    MAX_GHOSTS,
    MAX_TERMS,
    MAX_VEHICLES,
    STRATEGIES,
    TERMS,
    VEHICLE_KINDS,
    check_cost,
    check_start,
    choices,
    field,
    shown,
    start_field,
    where,
)
from app.scenario.model import (
    Bookmark,
    GhostSpec,
    OtherSpec,
    Scenario,
    ScenarioError,
    StrategySpec,
)
from dynamics.control import Gains
from dynamics.fleet import Separation
from dynamics.vehicles import RobotParts, TwoWheeledRobot
from surfaces.moving import Mover

MAX_BYTES = 10_000_000
"""The largest scenario file read (checked before parsing)."""
MAX_DEPTH = 20
"""The deepest nesting of ``[`` and ``{`` in a file (checked before parsing)."""

_MISSING = object()
TOP = (
    "name",
    "description",
    "duration",
    "vehicle",
    "start",
    "strategy",
    "surface",
    "others",
    "movers",
    "separation",
    "compare",
    "bookmarks",
)


# -- reading -------------------------------------------------------------------------------------


def _unknown_keys(table: dict, allowed: set[str], path: str) -> None:
    extra = sorted(set(table) - allowed, key=repr)
    if extra:
        raise ScenarioError(
            f"{where(path, extra[0])}: unknown key; allowed here: {', '.join(sorted(allowed))}"
        )


def _table(doc: dict, key: str, path: str = "", default: Any = _MISSING) -> dict:
    value = doc.get(key, _MISSING)
    if value is _MISSING:
        if default is _MISSING:
            raise ScenarioError(f"{where(path, key)}: missing; a table is required")
        return default
    if not isinstance(value, dict):
        raise ScenarioError(f"{where(path, key)} = {shown(value)}: must be a table")
    return value


def _kind(table: dict, path: str, kinds, default: Any = _MISSING) -> str:
    value = table.get("kind", default)
    name = where(path, "kind")
    if value is _MISSING:
        raise ScenarioError(f"{name}: missing; one of {choices(kinds)}")
    if not isinstance(value, str) or value not in kinds:
        raise ScenarioError(f"{name} = {shown(value)}: must be one of {choices(kinds)}")
    return value


def _array(doc: dict, key: str, limit: int) -> list:
    raw = doc.get(key, [])
    if not isinstance(raw, list):
        raise ScenarioError(f"{key} = {shown(raw)}: must be an array of tables [[{key}]]")
    if len(raw) > limit:
        raise ScenarioError(f"{key}: {len(raw)} given; at most {limit} allowed")
    for i, t in enumerate(raw):
        if not isinstance(t, dict):
            raise ScenarioError(f"{key}[{i}] = {shown(t)}: must be a table")
    return raw


def _record(
    table: dict, cls: type, owner: str, path: str, *, extra_keys=(), defaults: Any = None
) -> dict[str, Any]:
    """The fields of dataclass ``cls`` read from ``table``: each checked by the table of fields
    under ``owner``, a missing one taken from ``defaults`` (``cls()``); a :class:`Gains` field is
    read from a nested table (or from ``table`` itself when ``cls.FLAT`` names it)."""
    flat = getattr(cls, "FLAT", ())
    names = [f.name for f in fields(cls)]
    gains_keys = {f.name for f in fields(Gains)}
    allowed = {*extra_keys, *(n for n in names if n not in flat), *(gains_keys if flat else ())}
    _unknown_keys(table, allowed, path)
    defaults = cls() if defaults is None else defaults
    out: dict[str, Any] = {}
    for name in names:
        default = getattr(defaults, name)
        if isinstance(default, Gains):
            sub = table if name in flat else _table(table, name, path, {})
            sub_path = path if name in flat else where(path, name)
            if name not in flat:
                _unknown_keys(sub, gains_keys, sub_path)
            kw = _record(sub, Gains, owner, sub_path, extra_keys=sub.keys(), defaults=default)
            out[name] = _build(Gains, kw, sub_path)
        elif name in table:
            out[name] = field(owner, name).parse(table[name], where(path, name), ScenarioError)
        else:
            out[name] = default
    return out


def _build(cls: Callable[..., Any], kwargs: dict, path: str):
    try:
        return cls(**kwargs)
    except ValueError as exc:  # e.g. a curve's waypoints that coincide
        raise ScenarioError(f"{path}: {exc}") from None


def _read_vehicle(vt: dict, kind: str, cls: type):
    """The [vehicle] table: its lumped parameters, or (a robot) its parts, from which the
    lumped set is made (:class:`dynamics.vehicles.RobotParts`)."""
    parts = {f.name for f in fields(RobotParts)} - {"rho", "d"}
    if kind == "robot" and parts & vt.keys():
        lumped = sorted({"m", "I_body", "J_roll"} & vt.keys())
        if lumped:
            raise ScenarioError(
                f"vehicle: {', '.join(lumped)} with a robot's parts ({', '.join(sorted(parts))}):"
                " give one form or the other"
            )
        kw = _record(vt, RobotParts, kind, "vehicle", extra_keys={"kind"})
        parts = _build(RobotParts, kw, "vehicle")
        return _build(TwoWheeledRobot.from_parts, {"parts": parts}, "vehicle")
    return _build(cls, _record(vt, cls, kind, "vehicle", extra_keys={"kind"}), "vehicle")


def _read_strategy(doc: dict, terms: tuple, path: str = "") -> StrategySpec:
    table = _table(doc, "strategy", path, {"kind": "descent"})
    at = where(path, "strategy")
    kind = _kind(table, at, tuple(STRATEGIES), "descent")
    cls = STRATEGIES[kind]
    spec = _build(cls, _record(table, cls, kind, at, extra_keys={"kind"}), at)
    if cls.NEEDS_PATH and not any(t.kind in ("curve", "curve_drive") for t in terms):
        raise ScenarioError(f"{at}.kind = {kind!r}: the surface needs a curve path term")
    return spec


def _read_ghost(t: dict, path: str, terms: tuple) -> GhostSpec:
    _unknown_keys(t, {"label", "vehicle", "strategy"}, path)
    kw: dict[str, Any] = {
        k: field("compare", k).parse(t[k], where(path, k), ScenarioError)
        for k in ("label", "vehicle")
        if k in t
    }
    if "strategy" in t:
        kw["strategy"] = _read_strategy(t, terms, path)
    return GhostSpec(**kw)


def _read_other(t: dict, path: str) -> OtherSpec:
    need = ("x", "y") if "waypoints" in t else ("x", "y", "x_f", "y_f")
    for k in need:
        if k not in t:
            raise ScenarioError(
                f"{where(path, k)}: missing; every other vehicle needs a start "
                "(x, y) and a goal (x_f, y_f) or a path (waypoints)"
            )
    other = _build(OtherSpec, _record(t, OtherSpec, "others", path), path)
    if other.waypoints:  # builds the curve: a path that cannot be made is refused here
        _build(
            TERMS["curve"],
            {"waypoints": other.waypoints, "closed": other.closed},
            where(path, "waypoints"),
        )
    return other


def from_dict(doc: Any) -> Scenario:
    """Build a scenario from parsed TOML; raise :class:`ScenarioError` on anything wrong."""
    if not isinstance(doc, dict):
        raise ScenarioError(f"the document must be a table, not {type(doc).__name__}")
    _unknown_keys(doc, set(TOP), "")
    top = {
        k: field("scenario", k).parse(doc[k], k, ScenarioError)
        for k in ("name", "description", "duration")
        if k in doc
    }

    vt = _table(doc, "vehicle")
    kind = _kind(vt, "vehicle", tuple(VEHICLE_KINDS))
    cls = VEHICLE_KINDS[kind]
    vehicle = _read_vehicle(vt, kind, cls)

    st = _table(doc, "start", "", {})
    names = [*cls.coordinates, *(f"{cls.coordinates[i]}dot" for i in cls.actuated)]
    _unknown_keys(st, set(names), "start")
    start = tuple(
        (k, start_field(k).parse(st[k], f"start.{k}", ScenarioError) if k in st else 0.0)
        for k in names
    )

    raw_terms = doc.get("surface", [])
    if not isinstance(raw_terms, list):
        raise ScenarioError(f"surface = {shown(raw_terms)}: must be an array of tables [[surface]]")
    if len(raw_terms) > MAX_TERMS:
        raise ScenarioError(f"surface: {len(raw_terms)} terms; at most {MAX_TERMS} allowed")
    terms = []
    for i, raw in enumerate(raw_terms):
        path = f"surface[{i}]"
        if not isinstance(raw, dict):
            raise ScenarioError(f"{path} = {shown(raw)}: must be a table")
        term_kind = _kind(raw, path, tuple(TERMS))
        term_cls = TERMS[term_kind]
        kw = _record(raw, term_cls, term_kind, path, extra_keys={"kind"})
        terms.append(_build(term_cls, kw, path))
    check_start(start, terms)
    strategy = _read_strategy(doc, tuple(terms))

    others = tuple(
        _read_other(t, f"others[{i}]") for i, t in enumerate(_array(doc, "others", MAX_VEHICLES))
    )
    movers = tuple(
        _build(Mover, _record(t, Mover, "movers", f"movers[{i}]"), f"movers[{i}]")
        for i, t in enumerate(_array(doc, "movers", MAX_VEHICLES))
    )
    check_cost(terms, others)
    ghosts = tuple(
        _read_ghost(t, f"compare[{i}]", tuple(terms))
        for i, t in enumerate(_array(doc, "compare", MAX_GHOSTS))
    )
    bookmarks = tuple(
        _build(Bookmark, _record(t, Bookmark, "bookmarks", f"bookmarks[{i}]"), f"bookmarks[{i}]")
        for i, t in enumerate(_array(doc, "bookmarks", MAX_BOOKMARKS))
    )
    sep = _table(doc, "separation", "", {})
    separation = _build(
        Separation, _record(sep, Separation, "separation", "separation"), "separation"
    )
    return Scenario(
        name=top.get("name", "unnamed"),
        description=top.get("description", ""),
        vehicle=vehicle,
        start=start,
        strategy=strategy,
        terms=tuple(terms),
        duration=top.get("duration", 20.0),
        others=others,
        movers=movers,
        separation=separation,
        ghosts=ghosts,
        bookmarks=bookmarks,
    )


def _depth(text: str) -> int:
    """The deepest nesting of brackets outside strings and comments (a cheap upper bound)."""
    depth = deepest = 0
    quote = ""
    comment = False
    for ch in text:
        if comment:
            comment = ch != "\n"
        elif quote:
            if ch == quote:
                quote = ""
        elif ch in "\"'":
            quote = ch
        elif ch == "#":
            comment = True
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    return deepest


def loads(text: str) -> Scenario:
    """A scenario from TOML text (at most 10 MB, nested at most :data:`MAX_DEPTH` deep)."""
    if len(text) > MAX_BYTES:
        raise ScenarioError(f"{len(text)} characters; at most {MAX_BYTES} allowed")
    if "[" * (MAX_DEPTH + 1) in text or ("{" in text and _depth(text) > MAX_DEPTH):
        raise ScenarioError(f"nested more than {MAX_DEPTH} deep; scenario files are flat tables")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"not valid TOML: {str(exc)[:200]}") from None
    except RecursionError:
        raise ScenarioError(f"nested more than {MAX_DEPTH} deep") from None
    return from_dict(doc)


def decode(raw: bytes, name: str) -> Scenario:
    """A scenario from a file's bytes (an upload or a file read): size, UTF-8, then TOML."""
    if len(raw) > MAX_BYTES:
        raise ScenarioError(f"{name}: {len(raw)} bytes; at most 10 MB allowed")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{name}: not UTF-8 text (byte {exc.start})") from None
    return loads(text)


def load(path: str | Path) -> Scenario:
    p = Path(path)
    try:
        if p.exists() and not p.is_file():  # a folder, a FIFO or a device would hang or fail
            raise ScenarioError(f"{p}: not a regular file")
        if p.is_file() and p.stat().st_size > MAX_BYTES:
            raise ScenarioError(f"{p}: {p.stat().st_size} bytes; at most 10 MB allowed")
        with open(p, "rb") as fh:
            raw = fh.read(MAX_BYTES + 1)
    except OSError as exc:
        raise ScenarioError(f"cannot read {p}: {exc.strerror}") from None
    return decode(raw, str(p))


# -- writing -------------------------------------------------------------------------------------


SIGNIFICANT = 12


def number_text(x: float) -> str:
    """A float as TOML text: 12 significant digits, |x| < 1e-12 as 0.0, always a float literal."""
    if abs(x) < 1e-12:
        return "0.0"
    text = f"{x:.{SIGNIFICANT}g}"
    return text if any(c in text for c in ".en") else text + ".0"


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return number_text(float(v))
    if isinstance(v, str):  # JSON's escapes are TOML's; TOML also wants DEL escaped
        return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def _plain(obj: Any, *, skip_empty: bool = False) -> dict[str, Any]:
    """A dataclass's fields as plain data (points as lists, gains as tables or flat)."""
    flat = getattr(obj, "FLAT", ())
    out: dict[str, Any] = {}
    for f in fields(obj):
        v = getattr(obj, f.name)
        if skip_empty and v == ():
            continue
        if is_dataclass(v) and not isinstance(v, type):
            if f.name in flat:
                out.update(_plain(v))
            else:
                out[f.name] = _plain(v)
        elif isinstance(v, tuple):  # points as [x, y] lists; a list of numbers as it is
            out[f.name] = [list(p) if isinstance(p, tuple) else p for p in v]
        else:
            out[f.name] = v
    return out


def to_dict(s: Scenario) -> dict:
    """The scenario as plain data (what :func:`dumps` writes)."""
    doc: dict[str, Any] = {"name": s.name, "description": s.description, "duration": s.duration}
    doc["vehicle"] = {"kind": s.vehicle_kind, **_plain(s.vehicle)}
    doc["start"] = dict(s.start)
    doc["strategy"] = {"kind": s.strategy.kind, **_plain(s.strategy)}
    doc["surface"] = [{"kind": t.kind, **_plain(t)} for t in s.terms]
    doc["others"] = [_plain(o, skip_empty=True) for o in s.others]
    doc["movers"] = [_plain(m, skip_empty=True) for m in s.movers]
    if s.separation != Separation():
        doc["separation"] = _plain(s.separation)
    doc["compare"] = [_plain_ghost(g) for g in s.ghosts]
    doc["bookmarks"] = [_plain(b, skip_empty=True) for b in s.bookmarks]
    return doc


def _plain_ghost(g: GhostSpec) -> dict[str, Any]:
    out: dict[str, Any] = {"label": g.label}
    if g.vehicle:
        out["vehicle"] = g.vehicle
    if g.strategy is not None:
        out["strategy"] = {"kind": g.strategy.kind, **_plain(g.strategy)}
    return out


def _dump_tables(name: str, table: dict) -> list[str]:
    """``table``'s keys, then its nested tables as ``[name.key]`` (and deeper)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in table.items() if not isinstance(v, dict)]
    for k, v in table.items():
        if isinstance(v, dict):
            lines += [f"[{name}.{k}]", *_dump_tables(f"{name}.{k}", v)]
    return lines


def as_saved(s: Scenario) -> Scenario:
    """``s`` as a file holds it: its numbers to 12 significant digits."""
    return loads(dumps(s))


def dumps(s: Scenario) -> str:
    """The scenario as TOML text that loads back to an equal scenario."""
    return dump_doc(to_dict(s))


def dump_doc(doc: dict) -> str:
    """A document of :func:`to_dict`'s shape as TOML text."""
    lines = [f"{k} = {_toml_value(doc[k])}" for k in ("name", "description", "duration")]
    nested: list[str] = []
    for table in ("vehicle", "start", "strategy", "separation"):
        if table not in doc:
            continue
        lines += ["", f"[{table}]"]
        for k, v in doc[table].items():
            if isinstance(v, dict):
                nested += ["", f"[{table}.{k}]"] + [f"{a} = {_toml_value(b)}" for a, b in v.items()]
            else:
                lines.append(f"{k} = {_toml_value(v)}")
        lines += nested
        nested = []
    for table in ("surface", "others", "movers"):
        for t in doc[table]:
            lines += ["", f"[[{table}]]"] + [f"{k} = {_toml_value(v)}" for k, v in t.items()]
    for t in doc.get("compare", []):
        lines += ["", "[[compare]]", *_dump_tables("compare", t)]
    for t in doc.get("bookmarks", []):
        lines += ["", "[[bookmarks]]"] + [f"{k} = {_toml_value(v)}" for k, v in t.items()]
    return "\n".join(lines) + "\n"


def write_atomic(path: str | Path, data: bytes) -> None:
    """Write atomically: a temporary file in the same folder, flushed, fsynced, renamed over
    ``path``. Only a regular file (or none yet) is replaced: a rename over a FIFO, a device or a
    symbolic link would put a new file in its place (as root, ``/dev/full`` itself), so those
    are refused (:func:`app.paths.check_target`) and nothing is written."""
    p = Path(path)
    check_target(p)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", dir=p.parent or ".")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save(s: Scenario, path: str | Path) -> None:
    """Write ``s`` to ``path`` atomically (see :func:`write_atomic`)."""
    write_atomic(path, dumps(s).encode("utf-8"))
