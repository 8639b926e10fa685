"""What the app explains: V* written out, what each built-in shows, and a lesson path.

:func:`formula` writes a scenario's V* as Unicode text, one line per term with the report's
equation numbers; :data:`NOTES` say, for each built-in, what to try, what to notice, and (for the
report's own figures) why the run does not settle as the report says; :data:`LESSONS` is the
order a lecture can take through them; :func:`errata` and :func:`equations` are the report's
errata and cited equations, shipped beside it. The viewer's Guide tab and the run's end message
read this module; it knows nothing of viser.

The file is long because its texts (a note for every built-in, the lesson path) are a table a
teacher reads and edits in one place.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from functools import cache
from importlib import resources

from app.scenario.builtins import BUILTINS
from app.scenario.model import Scenario
from app.text import plain
from dynamics.geometry import controllability


@cache
def errata() -> str:
    """The report's errata and checked claims (``ERRATA.md``, shipped with the app), as the
    Guide tab opens them: what the lessons' "(ERRATA)" refers to."""
    return resources.files("app.scenario").joinpath("ERRATA.md").read_text(encoding="utf-8")


@cache
def equations() -> str:
    """The report's equations that the app's texts cite, written out, each with what the errata
    say of it (``EQUATIONS.md``, shipped with the app), as the Guide tab opens them."""
    return resources.files("app.scenario").joinpath("EQUATIONS.md").read_text(encoding="utf-8")


CITED = re.compile(r"(?<![\d.§])(\d\.\d\.\d+)(?![\d.])")
"""An equation number as the app's texts cite it, inside parentheses: "(6.4.2)", "(Fig 6.4,
6.4.3)" (a section is written "§6.5.2", an example "Example 5.2.4")."""

NOT_EQUATIONS = re.compile(r"\b(?:Examples?|Fig(?:ure)?) \d+(?:\.\d+)*")


def cited(text: str) -> set[str]:
    """The equation numbers that ``text`` cites."""
    groups = re.findall(r"\(([^()]*)\)", NOT_EQUATIONS.sub("", text))
    return {n for g in groups for n in CITED.findall(g)}


NOISE = 1e-9
"""Numbers below this in size are printed as 0 (a goal at 10 cos(3π/2) = −1.8e−15 is at 0)."""


def _n(v: float) -> str:
    """A number as a formula shows it: 3 significant digits, no '+0', '−' for minus, round-off
    noise as 0."""
    text = f"{0.0 if abs(v) < NOISE else v:.3g}"
    return text.replace("-", "−")


def _shift(sym: str, v: float) -> str:
    """'x', 'x − 3' or 'x + 3'."""
    if abs(v) < NOISE:
        return sym
    return f"{sym} − {_n(v)}" if v > 0 else f"{sym} + {_n(-v)}"


def _square(sym: str, v: float) -> str:
    """'x²' or '(x − 3)²'."""
    return f"{sym}²" if abs(v) < NOISE else f"({_shift(sym, v)})²"


def _w(weight: float) -> str:
    return "" if weight == 1 else f"{_n(weight)}·"


def term_formula(t) -> str:
    """One term of V* as Unicode text, with the report's equation where it has one."""
    k = t.kind
    if k == "goal":
        cap = f", slope capped at {_n(t.max_slope)}" if t.max_slope else ""
        return (
            f"{_w(t.weight)}½({_square('x', t.x_f)} + {_square('y', t.y_f)})"
            f"   bowl at the goal (Fig 6.4, 6.4.3){cap}"
        )
    if k == "line":
        return (
            f"{_w(t.weight)}½ n²,  n = ({_shift('y', t.y_f)}) cos β − ({_shift('x', t.x_f)}) sin β,"
            f" β = {_n(t.beta)}   trough along a line (6.5.1, ERRATA 7's normal form)"
        )
    if k == "path":
        if t.shape == "line":
            centre = _shift("y", t.y0)
        else:
            centre = f"y − {_n(t.amplitude)} sin({_n(t.wavenumber)} x)" + (
                f" − {_n(t.y0)}" if t.y0 else ""
            )
        label = "PT-1" if t.shape == "line" else "PT-2"
        return f"{_w(t.weight)}½({centre})²   path trough {label} (§6.5.2)"
    if k == "drive":
        if t.gamma == 0:
            return f"−{_w(t.weight)}{_n(t.c)} x   drive (§6.5.2, 6.5.1)"
        return f"−{_w(t.weight)}{_n(t.c)} (x cos {_n(t.gamma)} + y sin {_n(t.gamma)})   drive"
    if k == "obstacle":
        return (
            f"{_w(t.weight)}{_n(t.alpha)}/2 · exp(−({_square('x', t.x_o)} + "
            f"{_square('y', t.y_o)})/{_n(t.beta)})   Gaussian obstacle (6.5.1, §6.5.3)"
        )
    if k == "barrier":
        return (
            f"{_n(t.strength)}·(1/(r − {_n(t.radius)}) − 1/{_n(t.width)})² for r < "
            f"{_n(t.radius + t.width)}, r = |p − ({_n(t.x_o)}, {_n(t.y_o)})|   keep-out barrier"
        )
    if k == "curve":
        shape = "loop" if t.closed else "path"
        n = len(t.waypoints)
        return f"{_w(t.weight)}½ d(p)²,  d the distance to a smooth {shape} of {n} points   trough"
    if k == "curve_drive":
        ease = "" if t.closed or t.ease == 0 else f", easing off over its last {_n(t.ease)} m"
        c = "" if t.c * t.weight == 1 else f"{_w(t.weight)}{_n(t.c)} "
        return (
            f"−{c}s(p),  s the arc length of the closest point{ease}"
            "   drive along the path (footnote 5)"
        )
    return k


def formula(s: Scenario) -> str:
    """V* of ``s`` as Markdown lines (Unicode, no LaTeX: viser's Markdown has none)."""
    if not s.terms:
        return "V* has no terms of its own: the strategy lays its surfaces (below)."
    lines = [f"- {term_formula(t)}" for t in s.terms[:12]]
    if len(s.terms) > 12:
        lines.append(f"- … and {len(s.terms) - 12} more terms")
    return "V* = the sum of\n" + "\n".join(lines)


STRATEGY_TEXT = {
    "descent": "Descent (6.4): the wheel torques match −∇V* projected onto D (6.2.7), with "
    "Rayleigh dissipation −a q̇ and the heading torque τ* = −K*(−sin θ·V_x/√(V_x²+1) + "
    "cos θ·V_y/√(V_y²+1)) (6.4.2), which turns the heading downhill.",
    "orient-settle": "Orient-Settle (section 6.5.1): first the trough V_O = ½(y − y_f − "
    "tan θ_f (x − x_f))² with K* > 0 turns and brings the {v} to the line; when |θ − θ_f| < ε "
    "the surface switches to V_S across it, with K* = 0.",
    "park": "Park: reach the line through the goal (trough V_O), turn to θ_f on it with a "
    "heading potential U(θ) = K_θ(1 − cos(θ − θ_f)) (conclusion 4), then roll along it to the "
    "goal with a second trough across.",
    "follow": "Follow: the path's trough and drive, with a path heading law "
    "τ* = −K_θ sin(θ − θ_d) − b(θ̇ − vκ) + a vκ, θ_d = θ_t − atan(k_n n), in place of (6.4.2).",
    "navigate": "Navigate: plan a route around the keep-out disks (grid A*), lay a trough and "
    "a drive along it, and follow it; the barriers stay in V*.",
}


@dataclass(frozen=True)
class Note:
    """What a built-in is for: what to try, what to notice, and what it does not do."""

    title: str
    try_: str
    notice: str
    caveat: str = ""
    """Why the run does not end at a settled goal (the report's figures), or a designed-in
    discontinuity of V*."""


NOTES: dict[str, Note] = {
    "bowl": Note(
        "Surfaces and the bowl (Fig 6.4)",
        "Press Reset and watch x, y on the Plots tab. Raise K* to 3, then lower a to 0.5.",
        "(x, y) creeps to the origin, but slowly (not exponentially), and θ never settles: "
        "the heading keeps turning as the downhill direction turns round the goal.",
        "As the report states it, θ never settles (ERRATA: the bowl's claims).",
    ),
    "orient-settle": Note(
        "Orient-Settle as the report states it (Fig 6.7)",
        "Watch the phase in the status line switch; change ε (Vehicle tab) and run again.",
        "On the orient trough the heading is pulled perpendicular to the line, so |θ − θ_f| < ε "
        "holds only briefly, far from the goal; the latched switch then settles there.",
        "Orient-Settle ends 4.9 from the goal, as the report's law is stated (ERRATA).",
    ),
    "line": Note(
        "Tracking a line, PT-1 (Fig 6.8)",
        "Set start y to 8, or K* to 1: the {v} still converges to y = 0.",
        "y → 0 exactly while the −x drive keeps the {v} rolling; θ → 0.",
        "The line has no end: the {v} rolls on along −x's slope.",
    ),
    "sine": Note(
        "Tracking a sine, PT-2 (Fig 6.9)",
        "Lower the drive's c on the Surface tab: the lag shrinks, the shape is followed worse.",
        "A persistent phase lag behind sin x, from the velocity the −x term imparts.",
        "The sine has no end: the {v} rolls on with a lag.",
    ),
    "obstacles": Note(
        "Obstacles too weak (Fig 6.10)",
        "Set start y to 1 so the {v} heads at a bump; then raise α to 8 and β to 1.5.",
        "From the stated start the {v} never comes near the bumps. With α = β = 1 a bump's "
        "steepest slope, α e^(−1/2)/√(2β) ≈ 0.43, is below the drive's 1: the {v} rolls over it.",
        "The report's start passes far from the obstacles (ERRATA): no avoidance is exercised.",
    ),
    "park": Note(
        "Parking: what Orient-Settle set out to do",
        "Drag the goal gizmo's ring to a new heading; click 'set goal' mode and place it.",
        "Approach the line, turn on it (heading potential), roll along it: it stops at the "
        "pose, with θ at θ_f, and stays still.",
    ),
    "demo": Note(
        "A path, obstacles in the way, and a goal",
        "Click the surface to place a bump on the path; switch 'Click on surface' to 'draw path'.",
        "The {v} leaves the path to pass each bump (their slope 2.8 beats the drive's 1), "
        "rejoins it, eases to a stop at the goal and stops turning (τ* fades where ∇V* → 0). A "
        "bump of yours right on the path can instead hold it (a local minimum of V*: the status "
        "line says so).",
    ),
    "figure-eight": Note(
        "Following a drawn path: a figure eight",
        "Raise k_n (lean back), or lower b; draw your own loop with 'draw path' + closed loop.",
        "The path heading law follows the curve with no lag through the crossing.",
        "A loop has no end, so no goal.",
    ),
    "keep-out": Note(
        "Barriers that hold",
        "Click 'set start' next to a disk, or raise the speed: the {v} never enters a ring.",
        "A barrier grows without bound at its radius, and W = V* + ½(mρ² + J_roll)φ̇² never "
        "increases, so no rolling motion can reach it. The route is planned around them.",
    ),
    "compare-park": Note(
        "Compare: Orient-Settle beside park",
        "Drag the timeline back to the switch and resume from there; add another ghost.",
        "The ghost parks at the pose in about 15 s; the report's Orient-Settle switches "
        "within a second and stops about 4.9 from the goal: the status line says which reached "
        "it and how far apart they ended.",
        "The report's Orient-Settle ends 4.9 from the goal (ERRATA); park is what it set out "
        "to do.",
    ),
    "compare-keep-out": Note(
        "Compare: descent beside navigate",
        "Move the start with 'set start': does descent ever get round?",
        "A goal bowl's slope points straight through the first disk: descent comes to rest "
        "behind it; navigate's planned route goes around every disk.",
        "Plain descent stops at a local minimum behind the first disk, by design of the lesson.",
    ),
    "compare-gains": Note(
        "Compare: K* = 1 beside K* = 6",
        "Add a ghost with another K* (Run tab, Compare) and compare three.",
        "Both reach y = 0; the stronger τ* turns the heading sooner, so its y falls faster (Plots: "
        "the dashed lines are the ghost's).",
        "The line has no end: both roll on along −x's slope.",
    ),
    "crossing": Note(
        "Several vehicles",
        "Pick another vehicle in the Run tab's picker to see its plots and status.",
        "Each vehicle sees the others as moving keep-out barriers, so they weave past each other.",
    ),
    "swarm": Note(
        "A crowd",
        "Watch the centre: all twenty paths cross there. Pick a vehicle in the Run tab to "
        "follow it; press Reset and watch again.",
        "Nobody plans: each only rolls down its own bowl and away from the others' barriers. "
        "Perfectly symmetric, they stop in a ring (the status line says stuck: a saddle of "
        "the summed surface) until rounding breaks the symmetry, then swirl through; no two "
        "come closer than the keep-out radius. With the robot, one can stay caught.",
    ),
}


@dataclass(frozen=True)
class Lesson:
    """One step of the lesson path: a built-in (on a vehicle kind), and what to say; its own
    try and notice where another step shows the same built-in (else the built-in's)."""

    scenario: str
    title: str
    say: str
    vehicle: str = "disk"
    try_: str = ""
    notice: str = ""


LESSONS: tuple[Lesson, ...] = (
    Lesson(
        "demo",
        "The idea in one picture",
        "A surface V* on the plane; its slope, turned into wheel torques (6.2.7), rolls the disk "
        "along a path, around bumps, to a goal. Click the surface to put a bump in its way.",
    ),
    Lesson(
        "bowl",
        "Surfaces and the bowl",
        "V* is a surface the disk rolls on; the bowl "
        "is the simplest. The controller turns its slope into wheel torques (6.2.7).",
    ),
    Lesson(
        "bowl",
        "The rolling loop's energy W",
        "On the Plots tab, W = V* + ½(mρ² + "
        "J_roll)φ̇² never increases (dW/dt = −aφ̇²), while V* + the full kinetic energy can: "
        "τ* pumps the spin energy (ERRATA).",
        try_="Open the Plots tab and watch the energy plot; lower a to 0.2 and press Reset.",
        notice="W falls at the rate aφ̇² and never rises; V* + the full kinetic energy rises "
        "whenever τ* spins the disk up.",
    ),
    Lesson(
        "line",
        "The line, PT-1",
        "A trough along y = 0 and a drive −x: the disk converges to the line exactly.",
    ),
    Lesson("sine", "The sine, PT-2", "The same on y = sin x: it tracks with a lag."),
    Lesson(
        "obstacles",
        "Obstacles too weak",
        "The report's bumps are too weak and out of the way; place your own with a click.",
    ),
    Lesson(
        "demo",
        "A trap: a local minimum of V*",
        "Where a bump's slope cancels the drive and the goal's pull, ∇V* = 0 away from the goal: "
        "the disk is held there, rocking. The status line says what holds it.",
        try_="Click the path at about (−4.6, 2.5) to put a bump right on it; press Reset if the "
        "{v} has passed. Then move the bump aside (Surface tab) or undo.",
        notice="The {v} rocks in front of the bump and gets no nearer the goal; within about 8 s "
        "the status line says stuck, where, and which term pushes back against which. Move the "
        "bump and it goes on.",
    ),
    Lesson(
        "keep-out",
        "Barriers that hold",
        "Barriers that grow without bound at a radius keep the disk out whatever its speed.",
    ),
    Lesson(
        "orient-settle",
        "Parking: Orient-Settle",
        "The report's two-phase strategy, as stated: it ends far from the goal.",
    ),
    Lesson(
        "park",
        "Parking that works",
        "A heading potential on the line (conclusion 4) parks the disk at the pose.",
    ),
    Lesson(
        "figure-eight",
        "Following a drawn path",
        "Draw a path in 'draw path' mode; the path heading law follows it.",
    ),
    Lesson(
        "line",
        "The robot: rank 4 and its conserved quantity",
        "The two-wheeled robot "
        "on the line: its brackets have rank 4, not 5, because θ − (ρ/d)(ψ_R − ψ_L) is "
        "conserved (ERRATA); the Vehicle tab shows it.",
        "robot",
        try_="Open the Vehicle tab: read the rank and the conserved quantity; press Reset and "
        "watch it stay constant while the robot converges to y = 0.",
        notice="The robot tracks the line: the same surface as step 4, its two wheel torques "
        "from the same matching (6.2.7). Its parameters are lumped, the centre of mass on "
        "the axle: m = m_c + 2m_w, I_body = I_c + 2(J_d + m_w d²/4) (the chassis's yaw "
        "inertia and each wheel's about a diameter, at d/2), J_roll = J_s (a wheel about its "
        "axle); d is the distance between the wheels. A file may give the parts instead.",
    ),
    Lesson(
        "crossing",
        "Several vehicles",
        "Five vehicles, each a moving barrier for the others, and a mover.",
    ),
)


def caveat(scenario: Scenario) -> str:
    """The built-in's caveat (why it does not settle at a goal), or '' (another scenario, or the
    built-in edited in its strategy or surface: the caveat was about those)."""
    note = NOTES.get(scenario.name)
    if not note:
        return ""
    own = BUILTINS.get(scenario.name)
    same = own is not None and (own.strategy, own.terms) == (scenario.strategy, scenario.terms)
    return note.caveat if same else ""


HIDDEN_DRIVE = (
    "The mesh leaves out the drive along the path (−c s): away from the path s jumps where two "
    "parts of it are equally near (and at a loop's seam), so as a height it would draw walls "
    "that are no force. The drive still acts: the force arrow at the vehicle shows it."
)


def _list_line(line: str) -> str:
    """One line of our own list as Markdown: its "- " a list item, the rest shown literally."""
    return "- " + plain(line[2:]) if line.startswith("- ") else plain(line)


def guide_text(s: Scenario, hidden_drive: bool = False, lesson: Lesson | None = None) -> str:
    """The Guide tab's Markdown for scenario ``s`` (``hidden_drive``: the mesh leaves out a
    drive along a path, and the text says why; ``lesson``: the step showing it, whose own try
    and notice come first). The text names the vehicle on screen."""
    note = NOTES.get(s.name)
    vehicle = s.vehicle_kind

    def m(text: str) -> str:
        return plain(text.replace("{v}", vehicle))

    parts = [f"### {m(note.title if note else s.name)}", m(s.description or "(no description)")]
    parts.append("\n".join(_list_line(line) for line in formula(s).split("\n")))
    parts.append(m(STRATEGY_TEXT.get(s.strategy.kind, "")))
    if note:
        parts.append(f"**Try:** {m(lesson.try_ if lesson and lesson.try_ else note.try_)}")
        notice = lesson.notice if lesson and lesson.notice else note.notice
        parts.append(f"**Notice:** {m(notice)}")
        if note.caveat:
            parts.append(f"**Note:** {m(note.caveat)}")
    if hidden_drive:
        parts.append(f"**The mesh:** {m(HIDDEN_DRIVE)}")
    return "\n\n".join(p for p in parts if p)


def lesson_index(name: str, vehicle: str) -> int | None:
    """The lesson that shows ``name`` on ``vehicle``, if one does."""
    for i, lesson in enumerate(LESSONS):
        if lesson.scenario == name and lesson.vehicle == vehicle:
            return i
    return None


@functools.lru_cache(maxsize=32)
def controllability_text(vehicle) -> str:
    """What the Lie algebra rank check finds for ``vehicle`` (exact brackets), as markdown."""
    r = controllability(vehicle.vector_fields(), vehicle.coordinates)
    claim = vehicle.report_rank_claim
    said = "as the report says" if claim == r.rank else f"the report says {claim}: see ERRATA"
    text = f"**Controllability (LARC):** rank {r.rank} of dim Q = {r.dimension} ({said}).  \n"
    if r.controllable:
        return text + "Every configuration can be reached: small-time locally controllable."
    kept = ", ".join(str(c) for c in r.conserved) or "a non-linear quantity"
    return text + (
        f"Conserved by every motion: **{kept}**; the vehicle moves on its "
        f"{r.rank}-dimensional level sets."
    )
