"""Benchmark: a 10 s passive scenario against a bare ``mujoco.rollout``.

Measures in one run, on this machine:
  * bare    -- ``mujoco.rollout`` of the same compiled rig model for the same
               number of physics steps (no Python in the loop, no road drive);
  * project -- ``simulate()`` of the scenario (dm_control task loop, road
               prescribed every RK4 stage, trace, metrics);
  * + recording -- writing ``recording.rrd`` of that result.
and prints the ratios.  Targets: project + recording <= 2x bare (native stage callbacks unless AFC_MUJOCO_NATIVE=0);
recording <= 20 % of the simulation's wall time.

    python benchmarks/bench_passive.py [--repeat 5] [--duration 10]
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

from baseline import bare_rollout, best  # noqa: E402  (benchmarks/baseline.py)

from afc_mujoco.actuation import NoStrut  # noqa: E402
from afc_mujoco.recording import write_recording  # noqa: E402
from afc_mujoco.rig import compile_rig  # noqa: E402
from afc_mujoco.scenario import parse_scenario  # noqa: E402
from afc_mujoco.simulation import simulate  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--duration", type=float, default=10.0)
    args = ap.parse_args()

    sc = parse_scenario({"name": "bench_passive", "duration": args.duration,
                         "road": {"kind": "sine", "amplitude": 0.035, "frequency": 1.5},
                         "controllers": [{"kind": "passive"}]})
    n = sc.n_control_steps * sc.sim.n_sub_steps

    model = compile_rig(spec_hook=NoStrut().spec_hook)
    bare = bare_rollout(model, n)

    result = {}

    def project():
        result["r"] = simulate(sc)

    tmp = Path(tempfile.mkdtemp())

    def record():
        r = result["r"]
        write_recording(tmp / "recording.rrd", sc.name, r.runs, {k: v.model for k, v in r.runs.items()})

    bare()
    project()
    record()
    t_bare = best(bare, args.repeat)
    t_proj = best(project, args.repeat)
    t_rec = best(record, args.repeat)

    print(f"passive rig, {args.duration:g} s simulated, {n} RK4 steps at {sc.sim.timestep * 1e3:g} ms "
          f"(best of {args.repeat})")
    print(f"{'':28} {'wall [s]':>10} {'us/step':>9} {'x bare':>8}")
    rows = [("bare mujoco.rollout", t_bare), ("afc-mujoco simulate()", t_proj),
            ("recording.rrd", t_rec), ("simulate() + recording", t_proj + t_rec)]
    for name, t in rows:
        print(f"{name:28} {t:10.4f} {t / n * 1e6:9.2f} {t / t_bare:8.2f}")
    print(f"\nratio (simulate + recording) / bare = {(t_proj + t_rec) / t_bare:.2f}   (target <= 2)")
    print(f"recording / simulation wall time   = {100 * t_rec / t_proj:.1f} %  (target <= 20 %)")


if __name__ == "__main__":
    main()
