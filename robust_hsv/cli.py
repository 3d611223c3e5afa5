"""The ``robust-hsv`` command line: ``plants``, ``design`` (and, as it lands, ``compare``).

Exit codes: 0 when the command ran, 2 for bad input (a one-line message on
stderr naming the problem, no traceback).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, like every other bad input here
        self.exit(2, f"{self.prog}: error: {message}\n")


def _floats(text: str):
    try:
        return [float(t) for t in text.replace(",", " ").split()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas or spaces, got {text!r}") from None


def _build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="robust-hsv", description="Robust-control design workbench for a flexible hypersonic vehicle.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    pl = sub.add_parser("plants", help="print the open-loop mode table of every family member and draw the pole map")
    pl.add_argument("--data", metavar="DIR", help="plant data folder (default: the repository's plants/)")
    pl.add_argument("--machs", type=_floats, metavar="M,...", help="Mach numbers (default: all in the data)")
    pl.add_argument("--alpha0s", type=_floats, metavar="A,...", help="alpha0 values in deg (default: the schedule grid)")
    pl.add_argument("--out", metavar="DIR", default="report", help="folder for the figure (default: ./report)")
    ds = sub.add_parser("design", help="synthesize design specs (designs/*.toml) and save the designs as JSON")
    ds.add_argument("specs", nargs="*", metavar="SPEC", help="spec files (default: every *.toml in --designs)")
    ds.add_argument("--designs", metavar="DIR", help="folder of spec files (default: the repository's designs/)")
    ds.add_argument("--data", metavar="DIR", help="plant data folder (default: the repository's plants/)")
    ds.add_argument("--out", metavar="DIR", default=None, help="where to write <name>.json (default: DESIGNS/built)")
    return p


def _load_specs(args):
    from .synthesis.specs import default_designs_dir, load_spec, reference_specs

    if getattr(args, "specs", None):
        return [load_spec(p) for p in args.specs]
    return reference_specs(args.designs or default_designs_dir())


def _cmd_design(args) -> int:
    from . import family
    from .synthesis import save_design
    from .synthesis.specs import default_designs_dir, spec_stations, synthesize

    specs = _load_specs(args)
    stations = sorted({x for s in specs for x in spec_stations(s)}) or None
    fam = family(sensor_stations=stations, data=args.data)
    out = Path(args.out) if args.out else Path(args.designs or default_designs_dir()) / "built"
    for spec in specs:
        d = synthesize(spec, fam)
        path = save_design(d, out / f"{d.name}.json")
        print(f"{d.summary()}\n  -> {path}")
    return 0


def _cmd_plants(args) -> int:
    from . import classify_poles, family
    from ._io import atomic_savefig
    from .plots import pole_map

    fam = family(args.machs, args.alpha0s, data=args.data)
    print(f"robust-hsv plants: {len(fam)} members from {fam.data.folder} (data identity {fam.data.identity[:12]})")
    for m in fam:
        t = classify_poles(m.sys)
        print()
        print(t.format(f"{m.name} deg: pitch root {t.pitch.s.real:+.4f} rad/s, "
                       f"min elastic damping {100 * t.min_elastic_damping:.2f} %"))
    out = Path(args.out) / "pole_map.png"
    fig = pole_map(fam)
    atomic_savefig(fig, out, dpi=130)
    print(f"\nwrote {out}")
    return 0


def main(argv=None) -> int:
    """Entry point of the ``robust-hsv`` console script."""
    parser = _build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "plants":
            return _cmd_plants(args)
        if args.command == "design":
            return _cmd_design(args)
    except (ValueError, TypeError) as exc:  # our errors subclass these; the message names the problem
        print(f"robust-hsv {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"robust-hsv {args.command}: error: {exc}", file=sys.stderr)
        return 2
    parser.error(f"unknown command {args.command!r}")
    return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
