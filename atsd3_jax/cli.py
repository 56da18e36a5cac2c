"""The ``atsd3`` command line."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _fidelity(args: argparse.Namespace) -> int:
    from envs.model import fidelity

    report = fidelity.report()
    fidelity.print_report(report)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1) + "\n")
        print(f"wrote {args.json}")
    return 0 if report["targets_met"] else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="atsd3",
        description="AT_SD3 gait adjustment on the MJX rebuild of the osim-rl L2M2019 22-muscle leg.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    fid = sub.add_parser(
        "fidelity",
        help="measure the MJCF leg against OpenSim (geometry at reference poses, dynamics replays)",
        description="Geometry and dynamics fidelity of the MJCF leg against the OpenSim original.",
    )
    fid.add_argument("--json", type=Path, default=None, help="also write the report as JSON here")
    fid.set_defaults(func=_fidelity)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
