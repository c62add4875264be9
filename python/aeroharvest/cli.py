"""The ``aeroharvest`` command line."""

from __future__ import annotations

import argparse
import json
import sys

from . import __version__, _core


def _info(args: argparse.Namespace) -> int:
    info = {"version": __version__, "core": _core.__file__, "threads": _core.thread_count()}
    if args.json:
        print(json.dumps(info))
    else:
        for k, v in info.items():
            print(f"{k}: {v}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="aeroharvest", description=__doc__)
    p.add_argument("--version", action="version", version=f"aeroharvest {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    info = sub.add_parser("info", help="version, core build and thread count")
    info.add_argument("--json", action="store_true", help="machine-readable output")
    info.set_defaults(func=_info)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
