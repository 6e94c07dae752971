"""Benchmark: wall time of a league suite (default: the shipped default suite), serial and on a
process pool of ``--workers`` workers, and their ratio; checks league.csv is byte-identical.

The default suite's target: <= 15 minutes on 2 workers on a 2-core machine with its default budget
and seeds (the run prints the target beside the time).  The
cores are shared with whatever else runs on the machine (the load average is printed before
and after); ``--set`` overrides shrink the suite for a quick look.

    python benchmarks/bench_league.py                                  # both: ~5 min x 2 ... serial ~2x longer
    python benchmarks/bench_league.py --only process                   # the 2-worker run alone
    python benchmarks/bench_league.py --suite scenarios/league/ci.toml # seconds
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

from afc_mujoco import assets  # noqa: E402
from afc_mujoco.studies.league import load_league, run_league, write_league_outputs  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--suite", type=Path, default=assets.scenarios_dir() / "league" / "default.toml")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--only", choices=("serial", "process"), help="run one executor only")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    args = p.parse_args()
    lg = load_league(args.suite, args.overrides)
    specs = [s for s in ("serial", f"process:{args.workers}") if args.only is None or s.startswith(args.only)]
    print(f"{lg.spec.name}: {len(lg.spec.schemes)} schemes, budget {lg.spec.tuning.budget} per scheme and seed, "
          f"{lg.spec.tuning.seeds} seed(s); load average before {os.getloadavg()[0]:.2f}")
    walls, csvs = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for spec in specs:
            t0 = time.perf_counter()
            res = run_league(lg, spec)
            walls[spec] = time.perf_counter() - t0
            out = Path(tmp) / spec.replace(":", "_")
            write_league_outputs(res, out)
            csvs[spec] = (out / "league.csv").read_bytes()
            print(f"{spec:>10}: {walls[spec]:8.1f} s wall = {walls[spec] / 60:.1f} min (tuning "
                  f"{res.times['tuning_s']:.1f} s, test {res.times['test_s']:.1f} s)"
                  + (f"; target <= 15 min on 2 workers: {'met' if walls[spec] <= 900 else 'NOT met'}"
                     if spec == "process:2" and not args.overrides else ""))
    if len(walls) == 2:
        a, b = specs
        print(f"ratio serial / {b}: {walls[a] / walls[b]:.2f}x; league.csv identical: {csvs[a] == csvs[b]}")
    print(f"load average after {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
