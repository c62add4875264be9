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


def _sweep(args: argparse.Namespace) -> int:
    """`aeroharvest sweep SWEEP.toml`: run (or resume) a sweep; see aeroharvest.sweep."""
    from .case import CaseError
    from .sweep import dask_executor, load_sweep, run_sweep

    try:
        sweep = load_sweep(args.sweep)
    except CaseError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    executor, close = None, None
    if args.scheduler or args.dask:
        executor, close = dask_executor(args.scheduler, workers=args.workers)
    try:
        report = run_sweep(
            sweep,
            store=args.store,
            executor=executor,
            workers=args.workers,
            threads=args.threads,
            retry_failed=not args.skip_failed,
            progress=not args.no_progress,
        )
    finally:
        if close is not None:
            close()
    summary = {
        "store": str(report.store),
        "index": str(report.store / "index.nc"),
        "points": report.total,
        "skipped": report.skipped,
        "computed": report.computed,
        "failed": int(report.index.attrs["failed"]),
        "recomputed_corrupt": report.recomputed_corrupt,
        "seconds": round(report.seconds, 3),
    }
    if args.json:
        print(json.dumps(summary))
    else:
        for k, v in summary.items():
            print(f"{k}: {v}")
        for i in range(report.total):
            if str(report.index.status[i].values) == "failed":
                print(f"failed point {i} ({report.index.point_hash[i].values}): {report.index.error[i].values}")
    return 1 if summary["failed"] else 0


def _add_sweep_parser(sub) -> None:
    sw = sub.add_parser("sweep", help="run or resume a sweep over case parameters (SWEEP.toml)")
    sw.add_argument("sweep", help="sweep file: a case plus a [sweep] table")
    sw.add_argument("--store", help="result directory (default: sweep.store of the file)")
    sw.add_argument("--workers", type=int, help="worker processes (default: one per core)")
    sw.add_argument("--threads", type=int, help="RAYON_NUM_THREADS per local worker (default: cores / workers)")
    where = sw.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing dask.distributed scheduler")
    where.add_argument("--dask", action="store_true", help="run on a local dask.distributed cluster")
    sw.add_argument("--skip-failed", action="store_true", help="do not retry points that failed before")
    sw.add_argument("--no-progress", action="store_true", help="no progress bar")
    sw.add_argument("--json", action="store_true", help="machine-readable summary")
    sw.set_defaults(func=_sweep)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="aeroharvest", description=__doc__)
    p.add_argument("--version", action="version", version=f"aeroharvest {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    info = sub.add_parser("info", help="version, core build and thread count")
    info.add_argument("--json", action="store_true", help="machine-readable output")
    info.set_defaults(func=_info)
    _add_sweep_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
