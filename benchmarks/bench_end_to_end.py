"""Benchmark: a whole `afc-mujoco run` of a long passive sine, against the bare RK4 loop.

Measures in one run, on this machine, for a passive run of ``--duration`` s (default 300 s, a
1.5 Hz 3.5 cm sine, figures on, no recording):
  * the whole process: ``python -m afc_mujoco run SCENARIO --no-record`` (best of ``--repeat``);
  * its parts, in this process: start-up (a fresh process importing what a run imports),
    simulation (``simulate()`` less its metrics), metrics, timeseries (timeseries.csv, with its
    MB/s), figures, and the previous Python ``%.12g`` CSV writer as the timeseries' baseline;
  * the bare loop: ``mujoco.rollout`` of the same compiled rig for the same physics steps.
Prints each part, the whole process against the bare loop (target <= 1.5x) and the CSV writer's
speed (target >= 100 MB/s) and its ratio to the previous writer.  Also times ``--version``,
``list`` and ``validate`` of a one-run scenario (targets 0.3 s, 1.0 s, 1.0 s).

    python benchmarks/bench_end_to_end.py [--duration 300] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

from baseline import bare_rollout, best  # noqa: E402  (benchmarks/baseline.py)

from afc_mujoco import metrics as _metrics  # noqa: E402
from afc_mujoco.actuation import NoStrut  # noqa: E402
from afc_mujoco.outputs import timeseries_csv, timeseries_table, write_outputs  # noqa: E402
from afc_mujoco.rig import RigParams, compile_rig  # noqa: E402
from afc_mujoco.scenario import load_scenario  # noqa: E402
from afc_mujoco.simulation import simulate  # noqa: E402

SCENARIO = """
name = "end_to_end_passive"
description = "A long passive sine: what a whole run costs around its physics"
duration = {duration}
[road]
kind = "sine"
amplitude = 0.035
frequency = 1.5
[[controllers]]
kind = "passive"
[output]
record = false
"""


def previous_csv(cols, names, values) -> str:
    """The writer timeseries.csv had before (Python's %.12g, row by row): the baseline."""
    lines = ["run," + ",".join(cols)]
    fmt = ",".join(["%.12g"] * len(cols))
    for name, row in zip(names, values):
        lines.append(name + "," + (fmt % tuple(row)).replace("nan", ""))
    return "\n".join(lines) + "\n"


def python_loop(model, n_steps: int):
    """The bare RK4 loop in Python: ``mj_step`` ``n_steps`` times (no road, no sensors, no trace)."""
    import mujoco
    data = mujoco.MjData(model)

    def loop():
        mujoco.mj_resetData(model, data)
        step = mujoco.mj_step
        for _ in range(n_steps):
            step(model, data)
    return loop


def process(argv: list[str], cwd: Path) -> float:
    """Wall time [s] of ``python -m afc_mujoco ARGV`` in a fresh process (it must succeed)."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "afc_mujoco", *argv], cwd=cwd, check=True, stdout=subprocess.DEVNULL,
                   env={**os.environ, "MUJOCO_GL": "disable"})
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=300.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    tmp = Path(tempfile.mkdtemp())
    path = tmp / "end_to_end.toml"
    path.write_text(SCENARIO.format(duration=args.duration))
    sc = load_scenario(path)
    n = sc.n_control_steps * sc.sim.n_sub_steps

    model = compile_rig(spec_hook=NoStrut().spec_hook)
    bare = bare_rollout(model, n)
    bare()
    t_bare = best(bare, args.repeat)
    t_loop = best(python_loop(model, n), 1)

    whole = min(process(["run", str(path), "--out", str(tmp / "out"), "--no-record"], tmp)
                for _ in range(args.repeat))
    startup = min(process(["validate", "passive_step"], tmp) for _ in range(args.repeat))

    box = {}
    t_sim = best(lambda: box.__setitem__("r", simulate(sc)), args.repeat)
    result = box["r"]
    run = result.runs["passive"]
    load = RigParams(**run.rig).static_tyre_load
    t_metrics = best(lambda: _metrics.compute_metrics(run.timeseries, static_tyre_load=load,
                                                      dt=sc.sim.control_timestep), args.repeat)
    cols, names, values = timeseries_table(result)
    box["csv"] = timeseries_csv(cols, names, values)
    t_csv = best(lambda: timeseries_csv(cols, names, values), args.repeat)
    t_prev = best(lambda: previous_csv(cols, names, values), 1)
    mb = len(box["csv"]) / 1e6

    from afc_mujoco.report import force_tracking_figure, responses_figure
    t_fig = best(lambda: (responses_figure(result), force_tracking_figure(result)), args.repeat)
    t_write = best(lambda: write_outputs(result, tmp / "in_process", record=False), args.repeat)

    print(f"passive sine, {args.duration:g} s simulated, {n} RK4 steps at {sc.sim.timestep * 1e3:g} ms, "
          f"{len(names)} rows (best of {args.repeat})")
    print(f"{'':34} {'wall [s]':>10} {'x bare':>8}")
    rows = [("bare mujoco.rollout", t_bare), ("bare Python mj_step loop", t_loop),
            ("start-up (validate, whole process)", startup),
            ("simulate() (with its metrics)", t_sim), ("  of which metrics", t_metrics),
            ("timeseries.csv", t_csv), ("figures", t_fig), ("write_outputs (every file)", t_write),
            ("whole `afc-mujoco run`", whole)]
    for name, t in rows:
        print(f"{name:34} {t:10.3f} {t / t_bare:8.2f}")
    print(f"\ntimeseries.csv: {mb:.1f} MB at {mb / t_csv:.0f} MB/s (target >= 100); previous writer "
          f"{len(previous_csv(cols, names, values)) / 1e6:.1f} MB in {t_prev:.2f} s: {t_prev / t_csv:.1f}x faster")
    print(f"ratio whole run / bare rollout = {whole / t_bare:.2f}, / bare Python mj_step loop = "
          f"{whole / t_loop:.2f}   (target <= 1.5)")

    small = {"--version": ["--version"], "list": ["list"], "validate passive_step": ["validate", "passive_step"]}
    targets = {"--version": 0.3, "list": 1.0, "validate passive_step": 1.0}
    print(f"\n{'start-up of':34} {'wall [s]':>10} {'target':>8}")
    for label, argv in small.items():
        t = min(process(argv, tmp) for _ in range(max(3, args.repeat)))
        print(f"{label:34} {t:10.3f} {targets[label]:8.1f}")


if __name__ == "__main__":
    main()
