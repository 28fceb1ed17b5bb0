"""``arti3d selfcheck``: run the geometry round trip on a generated door and print the report."""

from __future__ import annotations

import argparse
import sys

NAME = "selfcheck"
HELP = "check the geometry core on a generated swinging door and print the round-trip errors"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's flags."""
    parser.add_argument("--size", default="640x480", help="image size WxH in pixels (default 640x480)")
    parser.add_argument("--frames", type=int, default=30, help="number of frames (default 30)")


def run(args: argparse.Namespace) -> int:
    """Print the table; exit 1 if any check is out of tolerance."""
    from arti3d.selfcheck import run_selfcheck

    try:
        width, height = (int(x) for x in args.size.lower().split("x"))
    except ValueError:
        sys.stderr.write(f"arti3d selfcheck: error: --size must look like 640x480. Got {args.size!r}\n")
        return 2
    rows = run_selfcheck(width, height, args.frames)
    out = sys.stdout
    out.write(f"geometry self-check: door 0.8 x 2.0 m at 2.5 m, 0->60 deg over {args.frames} frames, "
              f"{width}x{height}\n")
    out.write(f"{'conversion':<48} {'max error':>12} {'unit':<4} {'tolerance':>10}  ok\n")
    for r in rows:
        out.write(f"{r.name:<48} {r.max_error:>12.3g} {r.unit:<4} {r.tolerance:>10.3g}  {'yes' if r.ok else 'NO'}\n")
    failed = [r.name for r in rows if not r.ok]
    out.write("all checks passed\n" if not failed else f"FAILED: {', '.join(failed)}\n")
    return 0 if not failed else 1
