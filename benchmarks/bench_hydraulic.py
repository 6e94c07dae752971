"""Benchmark: 10 s with the hydraulic strut and its force loop against a bare
``mujoco.rollout`` of the same compiled model and number of physics steps.

In one run, on this machine:
  * bare    -- ``mujoco.rollout`` of the rig model with the strut's state
               actuator (no Python in the loop: the user dynamics are inert);
  * project -- ``simulate()`` of a PID-AFC run with the hydraulic strut:
               dm_control loop at 1 kHz, the strut's ODEs integrated by RK4 at
               every stage through the MuJoCo callbacks, force loop, trace;
and prints the ratio (target: <= 2.5x; the stage callbacks are native unless AFC_MUJOCO_NATIVE=0).

    python benchmarks/bench_hydraulic.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "disable")

from baseline import bare_rollout, best  # noqa: E402  (benchmarks/baseline.py)

from afc_mujoco.actuation import make_adapter  # noqa: E402
from afc_mujoco.rig import compile_rig  # noqa: E402
from afc_mujoco.scenario import parse_scenario  # noqa: E402
from afc_mujoco.simulation import simulate  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--duration", type=float, default=10.0)
    args = ap.parse_args()
    sc = parse_scenario({
        "name": "bench_hydraulic", "duration": args.duration,
        "sim": {"timestep": 0.0005, "control_timestep": 0.001},
        "road": {"kind": "sine", "amplitude": 0.035, "frequency": 1.5},
        "actuator": {"kind": "hydraulic"},
        "force_loop": {"kp": 0.684, "ki": 84.0, "compensation": "flow"},
        "controllers": [{"kind": "pid_afc"}]})
    n = sc.n_control_steps * sc.sim.n_sub_steps
    adapter = make_adapter("hydraulic", param_set=None, params={})
    model = compile_rig(timestep=sc.sim.timestep, spec_hook=adapter.spec_hook)
    bare = bare_rollout(model, n)

    def project():
        simulate(sc)

    bare()
    project()
    t_bare, t_proj = best(bare, args.repeat), best(project, args.repeat)
    print(f"hydraulic strut + force loop + PID-AFC, {args.duration:g} s, {n} RK4 steps at "
          f"{sc.sim.timestep * 1e3:g} ms, control at 1 kHz (best of {args.repeat})")
    print(f"{'':26} {'wall [s]':>9} {'us/step':>8}")
    print(f"{'bare mujoco.rollout':26} {t_bare:9.4f} {t_bare / n * 1e6:8.2f}")
    print(f"{'afc-mujoco simulate()':26} {t_proj:9.4f} {t_proj / n * 1e6:8.2f}")
    print(f"\nratio simulate / bare = {t_proj / t_bare:.2f}   (target <= 2.5)")


if __name__ == "__main__":
    main()
