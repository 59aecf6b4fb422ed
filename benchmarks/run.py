"""Run every benchmark (benchmarks/bench_*.py) and print a table, or JSON rows with --json.

Each row is ``{"operation", "n", "modman_us", "peer", "peer_us", "ratio"}`` (plus optional keys
such as ``success``); ``ratio`` is peer time / modman time, so > 1 means modman is faster. modman
and its peer run side by side in the same process, interleaved, and each time is the median of
several repeats: this machine is shared and noisy, and the ratio is the number to read.

Usage: .venv/bin/python benchmarks/run.py [--json] [--only NAME] [--quick]
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", action="store_true", help="print a JSON list of rows")
    parser.add_argument("--only", default=None, help="run only benchmarks/bench_<ONLY>.py")
    parser.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run)")
    args = parser.parse_args()
    names = sorted(p.stem for p in HERE.glob("bench_*.py"))
    if args.only:
        names = [n for n in names if n == f"bench_{args.only}"]
    rows: list[dict[str, Any]] = []
    start = time.perf_counter()
    for name in names:
        module = importlib.import_module(name)
        rows.extend(module.run(quick=args.quick))
    elapsed = time.perf_counter() - start
    if args.json:
        print(json.dumps(rows, indent=1))
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"modman benchmarks ({elapsed:.0f} s)")
    for col in ("operation", "n", "modman (us)", "peer", "peer (us)", "ratio peer/modman"):
        table.add_column(col, justify="left" if col in ("operation", "peer") else "right")
    for r in rows:
        extra = f" [{r['success']}]" if "success" in r else ""
        table.add_row(
            r["operation"] + extra,
            str(r["n"]),
            f"{r['modman_us']:.3g}",
            r["peer"],
            "-" if r["peer_us"] is None else f"{r['peer_us']:.3g}",
            "-" if r["ratio"] is None else f"{r['ratio']:.2f}x",
        )
    Console().print(table)


if __name__ == "__main__":
    main()
