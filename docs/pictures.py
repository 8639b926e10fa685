"""Make the README's and the docs' pictures with the project's own commands (run it yourself).

    python docs/pictures.py            # every picture into docs/img/
    python docs/pictures.py demo park  # only those

Each picture is one ``virtual-surfaces record ... --out FILE.gif|png`` (a GIF plays the run, a
PNG is its last frame) or one ``virtual-surfaces sweep SCENARIO`` (a basin map), on a built-in
or on a scenario file written here from one (a click's bump, a lesson's vehicle). Each file
must stay under 1 MB; the script says so if one does not.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

DOCS = Path(__file__).resolve().parent
IMG = DOCS / "img"
sys.path.insert(0, str(DOCS.parent))

from app.scenario.builtins import BUILTINS  # noqa: E402
from app.scenario.guide import LESSONS  # noqa: E402
from app.scenario.toml import dumps  # noqa: E402
from surfaces.terms import GaussianObstacle  # noqa: E402

MAX_BYTES = 1_000_000
LESSON_SECONDS = 20.0
"""Simulated seconds a lesson's picture shows (or the scenario's duration, if shorter)."""


def command(*args: str) -> None:
    cmd = [sys.executable, "-m", "app", *args]
    print("$ virtual-surfaces " + " ".join(args), flush=True)
    subprocess.run(cmd, check=True, cwd=DOCS.parent, stdout=subprocess.DEVNULL)


def scenario_file(scenario, folder: Path, name: str) -> str:
    path = folder / f"{name}.toml"
    path.write_text(dumps(scenario))
    return str(path)


def pictures(folder: Path) -> dict[str, tuple[str, ...]]:
    """Each picture's file name and the command's arguments that make it."""
    demo = BUILTINS["demo"]
    bump = demo.with_terms((*demo.terms, GaussianObstacle(4.5, -0.6, alpha=8.0, beta=1.5)))
    out: dict[str, tuple[str, ...]] = {
        "demo.gif": ("record", "demo", "--t-end", "32", "--fps", "4"),
        "demo.png": ("record", "demo", "--t-end", "30"),
        "bump.png": (
            "record",
            scenario_file(replace(bump, name="a click's bump"), folder, "bump"),
            "--t-end",
            "40",
        ),
        "park.png": ("record", "park", "--t-end", "40"),
        "crossing.png": ("record", "crossing", "--t-end", "25"),
        "keep-out.png": ("record", "keep-out", "--t-end", "60"),
        "basins.png": ("sweep", "park", "--grid", "60", "--t-end", "40"),
    }
    for k, lesson in enumerate(LESSONS):
        s = BUILTINS[lesson.scenario].with_vehicle_kind(lesson.vehicle)
        source = lesson.scenario
        if lesson.vehicle != BUILTINS[lesson.scenario].vehicle_kind:
            source = scenario_file(s, folder, f"lesson-{k + 1:02d}")
        t = min(LESSON_SECONDS, s.duration)
        out[f"lesson-{k + 1:02d}.png"] = ("record", source, "--t-end", f"{t:g}")
    return out


def main() -> int:
    IMG.mkdir(exist_ok=True)
    wanted = sys.argv[1:]
    too_big = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, args in pictures(Path(tmp)).items():
            if wanted and Path(name).stem not in wanted and name not in wanted:
                continue
            target = IMG / name
            if args[0] == "sweep":  # a basin map: PREFIX.png and PREFIX.csv
                prefix = Path(tmp) / Path(name).stem
                command(*args, "--out", str(prefix))
                target.write_bytes(prefix.with_suffix(".png").read_bytes())
            else:
                command(*args, "--out", str(target))
            size = target.stat().st_size
            print(f"  {target.relative_to(DOCS.parent)}: {size / 1e3:.0f} kB")
            if size > MAX_BYTES:
                too_big.append(name)
    if too_big:
        print(f"over {MAX_BYTES / 1e6:g} MB: {', '.join(too_big)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
