"""The ``virtual-surfaces`` command line: one entry point, a subcommand per job."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from importlib.metadata import PackageNotFoundError, version

import numpy as np

from dynamics import engine
from dynamics.geometry import controllability, evaluate
from dynamics.vehicles import VEHICLES


def _version() -> str:
    try:
        return version("virtual-surfaces")
    except PackageNotFoundError:  # running from a source tree that was not installed
        return "0+unknown"


class UsageError(Exception):
    """A bad command-line value: reported in one line, exit status 2."""


def _parse_params(items: Sequence[str], cls) -> dict[str, float]:
    allowed = [f for f in cls.__dataclass_fields__]
    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or name not in allowed:
            raise UsageError(
                f"--param {item!r}: expected NAME=VALUE with NAME one of {', '.join(allowed)}"
            )
        try:
            number = float(value)
        except ValueError:
            raise UsageError(f"--param {name}={value!r}: the value must be a number") from None
        if not (np.isfinite(number) and number > 0):
            raise UsageError(f"--param {name}={value!r}: must be a finite number > 0")
        out[name] = number
    return out


def _fmt_vector(v: np.ndarray, names: Sequence[str]) -> str:
    terms = [f"{c:+.4g} ∂{n}" for c, n in zip(v, names, strict=True) if abs(c) > 1e-12]
    return " ".join(terms) if terms else "0"


def cmd_check(args: argparse.Namespace) -> int:
    kinds = list(VEHICLES) if args.vehicle == "all" else [args.vehicle]
    for kind in kinds:
        cls = VEHICLES[kind]
        vehicle = cls(**_parse_params(args.param, cls))
        names = vehicle.coordinates
        q = np.zeros(vehicle.n)
        q[2] = np.pi / 6
        print(f"== {vehicle.name}: {vehicle}")
        print(f"   Q has coordinates q = ({', '.join(names)}), dim Q = {vehicle.n}")
        print(f"   values below at q* = ({', '.join(f'{v:.4g}' for v in q)}) (theta = pi/6)")
        print("   D = ker Omega, spanned by")
        for name, X in vehicle.vector_fields().items():
            print(f"     {name} = {_fmt_vector(evaluate(X, q), names)}")
        P_D, _ = engine.projections(vehicle, q)
        print(f"   P_D is the G-orthogonal projection onto D: rank {np.linalg.matrix_rank(P_D)}")
        report = controllability(vehicle.vector_fields(), names)
        print("   Lie brackets ([X, Y] = (DY)X - (DX)Y) that raise the rank:")
        for b in report.spanning:
            print(f"     {b.name:<18} = {_fmt_vector(evaluate(b.field, q), names)}")
        print(f"   rank {report.rank} (at {len(report.samples)} random configurations)")
        print(f"   verdict: {report.verdict()}")
        claim = vehicle.report_rank_claim
        agrees = "confirmed" if claim == report.rank else "NOT confirmed (see ERRATA)"
        print(f"   the report claims rank {claim}: {agrees}")
        if report.conserved:
            for c in report.conserved:
                print(f"   conserved: {c}  (its differential annihilates every bracket)")
        elif not report.controllable:
            print("   the annihilating one-forms vary with q: no linear conserved quantity")
        else:
            print("   conserved: none")
        print()
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="virtual-surfaces",
        description=(
            "Steer nonholonomic vehicles with virtual surfaces. "
            "Run a subcommand; `virtual-surfaces SUBCOMMAND --help` explains each."
        ),
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="SUBCOMMAND")

    p = sub.add_parser(
        "check",
        help="controllability of the vehicles by the Lie algebra rank condition",
        description=(
            "Print, for each vehicle, the distribution D, the Lie brackets that reach the rank, "
            "the verdict of the Lie algebra rank condition and any conserved quantity."
        ),
    )
    p.add_argument("vehicle", nargs="?", default="all", choices=[*VEHICLES, "all"])
    p.add_argument(
        "--param", action="append", default=[], metavar="NAME=VALUE",
        help="a physical parameter, e.g. --param rho=0.5 (repeatable)",
    )  # fmt: skip
    p.set_defaults(func=cmd_check)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return args.func(args)
    except UsageError as exc:
        print(f"virtual-surfaces {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
