"""Benchmark: sweep throughput of each executor, measured in one run, against serial.

N cases (default 1000) of one run (default ``pid_afc``) of a scenario (default
the seed's 1.5 Hz, 3.5 cm sine on alleyne_hedrick with the IDEAL actuator --
pass ``--scenario`` for the hydraulic strut when it lands), ``--duration``
seconds each (default 5), the sprung mass drawn uniformly within ±10 % so that
no two cases are equal.  Each executor -- serial (one core), a process pool
and a Dask local cluster of ``--workers`` single-threaded processes -- is
started and warmed first (its start-up is printed apart), then runs the same
sweep; the script checks that results.csv is byte-identical across executors
and prints the throughput in simulated seconds per wall second and its ratio
to serial.  Target (issue "Studies"): >= 1.8x serial with 2 workers.

The cores are shared with whatever else runs on the machine (the load
average is printed before and after): ``--repeat R`` runs the executors in
turn R times and keeps each one's best wall time, so a burst of other work
hurts one round, not the result.  Because other work still skews wall time,
the CPU the sweep costs is printed too -- this process's CPU during the sweep
plus, for cases run elsewhere, each worker process's CPU (all its threads:
Dask's event loop and profiler included) during its cases -- and from it the
speed-up the executor's overhead allows on N otherwise idle cores:
N x serial CPU / executor CPU.

    python benchmarks/bench_sweep.py                 # 1000 cases: ~2 min serial + ~1 min each parallel
    python benchmarks/bench_sweep.py --cases 40      # quick look (~25 s in all)
    python benchmarks/bench_sweep.py --cases 200 --repeat 3
    python benchmarks/bench_sweep.py --scenario scenarios/seed/<hydraulic>.toml --run pid_afc
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

from afc_mujoco import assets  # noqa: E402
from afc_mujoco.studies.executors import make_executor, worker_init  # noqa: E402
from afc_mujoco.studies.sweep import load_sweep, results_csv, results_table, run_sweep  # noqa: E402

DEFAULT_SCENARIO = assets.scenarios_dir() / "seed" / "ch7_fig11_sine_1p5hz_3p5cm_alleyne_hedrick.toml"


def _sweep_file(folder: Path, scenario: Path, run: str, cases: int, duration: float) -> Path:
    p = folder / "bench_sweep.toml"
    p.write_text(f'name = "bench_sweep"\nscenario = "{scenario.resolve()}"\nseed = 0\n'
                 f'set = ["duration={duration!r}"]\nruns = ["{run}"]\n'
                 f'[monte_carlo]\nn = {cases}\n"rig.sprung_mass" = {{ dist = "uniform", low = 261.0, high = 319.0 }}\n')
    return p


def _warm(ex, workers: int) -> None:
    """Start every worker and import the simulation there."""
    for f in [ex.submit(time.sleep, 0.3) for _ in range(2 * workers)]:
        f.result()
    for f in [ex.submit(worker_init) for _ in range(2 * workers)]:
        f.result()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=1000)
    ap.add_argument("--duration", type=float, default=5.0, help="simulated seconds per case")
    ap.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO)
    ap.add_argument("--run", default="pid_afc", help="the scenario's run to keep")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=1, help="rounds over the executors; the best wall time counts")
    ap.add_argument("--executors", default="serial,process,dask-local",
                    help="comma-separated: serial, process, dask-local (with --workers each)")
    args = ap.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    sweep = load_sweep(_sweep_file(tmp, args.scenario, args.run, args.cases, args.duration))
    simulated = args.cases * args.duration
    print(f"{args.cases} cases x {args.duration:g} s of {args.run!r} ({args.scenario.name}), "
          f"{args.workers} workers, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    best: dict[str, tuple] = {}
    csvs = {}
    for _ in range(args.repeat):
        for name in args.executors.split(","):
            spec = name if name == "serial" else f"{name}:{args.workers}"
            t0 = time.perf_counter()
            ex = make_executor(spec)
            _warm(ex, 1 if name == "serial" else args.workers)
            startup = time.perf_counter() - t0
            c0 = time.process_time()
            try:
                res = run_sweep(sweep, ex)
            finally:
                ex.shutdown(wait=True)
            me = f":{os.getpid()}"
            cpu = time.process_time() - c0 + sum(c.cpu_time for c in res.cases if not c.worker.endswith(me))
            csvs[spec] = results_csv(*results_table(res))
            failed = sum(1 for c in res.cases if c.error or any(r.error for r in c.runs))
            row = (res.executor, startup, res.wall_time, simulated / res.wall_time, failed, cpu,
                   1 if name == "serial" else args.workers)
            if spec not in best or row[2] < best[spec][2]:
                best[spec] = row
    rows = list(best.values())

    serial = rows[0] if rows and rows[0][0] == "serial" else None
    print(f"\n{'executor':<38} {'start-up [s]':>12} {'wall [s]':>9} {'sim s / wall s':>15} {'vs serial':>10} "
          f"{'CPU [s]':>8} {'CPU-bound':>10} {'failed':>7}")
    for label, startup, wall, thr, failed, cpu, n in rows:
        ratio = f"{thr / serial[3]:.2f}x" if serial else "-"
        bound = f"{n * serial[5] / cpu:.2f}x" if serial else "-"
        print(f"{label:<38} {startup:>12.2f} {wall:>9.2f} {thr:>15.1f} {ratio:>10} {cpu:>8.2f} {bound:>10} {failed:>7}")
    same = len(set(csvs.values())) == 1
    print(f"\nresults.csv identical across executors: {'yes' if same else 'NO'}; "
          f"load average now {os.getloadavg()[0]:.2f}")
    if not same:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
