"""The ``robust-hsv`` command line's grammar: its commands, their flags and help, and ``--version``
(:mod:`robust_hsv.cli` runs them)."""

from __future__ import annotations

import argparse
import re

__all__ = ["build_parser"]


class _Parser(argparse.ArgumentParser):
    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        # let "--alpha0s -1,0,1" through: a leading minus followed by digits and commas is a value, not a flag
        self._negative_number_matcher = re.compile(r"^-\d[\d.,eE+-]*$")

    def error(self, message):  # one line, exit 2, like every other bad input here
        self.exit(2, f"{self.prog}: error: {message}\n")


def _floats(text: str):
    try:
        return [float(t) for t in text.replace(",", " ").split()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas or spaces, got {text!r}") from None


def _version() -> str:
    """The installed distribution's version (its metadata: what pip installed)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("robust-hsv")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown (not installed: pip install -e .)"


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="robust-hsv", description="Robust-control design workbench for a flexible hypersonic vehicle.")
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    pl = sub.add_parser("plants", help="print the open-loop mode table of every family member and draw the pole map")
    pl.add_argument("--data", metavar="DIR", help="plant data folder (default: the repository's plants/)")
    pl.add_argument("--machs", type=_floats, metavar="M,...", help="Mach numbers (default: all in the data)")
    pl.add_argument(
        "--alpha0s", type=_floats, metavar="A,...", help="alpha0 values in deg (default: the schedule grid)"
    )
    pl.add_argument("--out", metavar="DIR", default="report", help="folder for the figure (default: ./report)")
    ds = sub.add_parser("design", help="synthesize design specs (designs/*.toml) and save the designs as JSON")
    ds.add_argument("specs", nargs="*", metavar="SPEC", help="spec files (default: every *.toml in --designs)")
    ds.add_argument("--designs", metavar="DIR", help="folder of spec files (default: the repository's designs/)")
    ds.add_argument("--data", metavar="DIR", help="plant data folder (default: the repository's plants/)")
    ds.add_argument("--out", metavar="DIR", default=None, help="where to write <name>.json (default: DESIGNS/built)")
    cp = sub.add_parser(
        "compare",
        help="synthesize the reference designs, validate them on every member, "
        "print the comparison and write tables and figures",
    )
    cp.add_argument("--out", metavar="DIR", default="report", help="output folder (default: ./report)")
    cp.add_argument(
        "--designs", metavar="NAMES", help="comma-separated design names from the designs folder (default: all)"
    )
    cp.add_argument("--designs-dir", metavar="DIR", help="folder of design specs (default: the repository's designs/)")
    cp.add_argument("--machs", type=_floats, metavar="M,...", help="Mach numbers of the family (default: all)")
    cp.add_argument(
        "--alpha0s", type=_floats, metavar="A,...", help="alpha0 values in deg (default: the schedule grid)"
    )
    cp.add_argument(
        "--station",
        type=float,
        metavar="X",
        help="sensor station (in) for the output-feedback designs (default: each spec's own)",
    )
    cp.add_argument("--data", metavar="DIR", help="plant data folder (default: the repository's plants/)")
    cp.add_argument("--no-robust", action="store_true", help="skip the robust stability margin")
    cp.add_argument("--no-figures", action="store_true", help="write the tables only")
    cp.add_argument(
        "--no-cache",
        action="store_true",
        help="compute every design again, reading and writing no "
        "run cache (default: a design whose spec, plant data, code and libraries match a stored run "
        "comes from the cache in ~/.cache/robust-hsv; ROBUST_HSV_CACHE=off does the same)",
    )
    cp.add_argument(
        "--jobs",
        type=int,
        metavar="N",
        help="designs made and judged at once, in worker processes (default: the free cores; 1: in this process)",
    )
    cp.add_argument(
        "--verbose",
        action="store_true",
        help="print every finding of every design in full (default: the three most binding, in short)",
    )
    cp.add_argument("--check", action="store_true", help="exit 1 unless every design's verdict is PASS (for use in CI)")
    cp.add_argument(
        "--update-readme",
        metavar="FILE",
        help="rewrite the results table between the "
        "'<!-- results:begin -->' and '<!-- results:end -->' "
        "markers of FILE (e.g. README.md) with this run's "
        "summary table",
    )
    pv = sub.add_parser(
        "prove",
        help="prove a design stable on the structural set scaled by k (branch-and-bound), "
        "with a budget of your choosing",
    )
    pv.add_argument("design", metavar="DESIGN", help="a design name from the designs folder")
    pv.add_argument(
        "--mach",
        type=float,
        required=True,
        metavar="M",
        help="the Mach number whose controller and structural set are proven",
    )
    pv.add_argument(
        "--k",
        type=float,
        required=True,
        metavar="K",
        help="the size of the box: 1 is the validation's "
        "structural set (elastic frequency +-10 %%, damping +-50 %%, the alpha0 spread)",
    )
    pv.add_argument(
        "--max-steps",
        type=int,
        default=400,
        metavar="N",
        help="D-G minimizations allowed (default 400; the validation's own branch-and-bound has 40)",
    )
    pv.add_argument("--designs-dir", metavar="DIR", help="folder of design specs (default: the repository's designs/)")
    pv.add_argument("--data", metavar="DIR", help="plant data folder (default: the repository's plants/)")
    return p
