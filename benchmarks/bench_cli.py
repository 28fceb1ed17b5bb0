"""Start-up time of the CLI: ``arti3d --help`` and ``arti3d run --help`` (median of N runs, each a new process).

Target: <= 1 s. The CLI imports torch, mediapipe and dask only in the commands that need them (checked without
timing by tests/test_cli_startup.py).

    .venv/bin/python benchmarks/bench_cli.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

ARTI3D = Path(sys.executable).with_name("arti3d")


def _time(args: list[str], repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        subprocess.run([str(ARTI3D), *args], check=True, stdout=subprocess.DEVNULL)
        out.append(time.perf_counter() - t)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"{'command':<24} {'median s':>9} {'min s':>7} {'max s':>7}   target <= 1 s")
    for cmd in (["--help"], ["run", "--help"], ["demo", "--help"], ["mine", "--help"]):
        times = _time(cmd, args.repeats)
        med = statistics.median(times)
        print(f"{'arti3d ' + ' '.join(cmd):<24} {med:>9.2f} {min(times):>7.2f} {max(times):>7.2f}   "
              f"{'met' if med <= 1.0 else 'NOT met'}")


if __name__ == "__main__":
    main()
