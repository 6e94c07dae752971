"""Benchmark: N PID-AFC runs with the hydraulic strut, batched against one by one.

In one run, on this machine: ``simulate_batch`` of N five-second cases (one
MjModel of N rigs) against ``simulate_run`` of the same cases in series, both
with the native stage callbacks.  Prints the physics rig-steps per second of
each and ``ratio batched / single = X`` (target >= 8; aim >= 300 k rig-steps/s).

    python benchmarks/bench_batch.py [--n 64] [--duration 5]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "disable")

from afc_mujoco import native  # noqa: E402
from afc_mujoco.batch import simulate_batch  # noqa: E402
from afc_mujoco.scenario import parse_scenario  # noqa: E402
from afc_mujoco.simulation import simulate_run  # noqa: E402


def case(i: int, duration: float):
    return parse_scenario({
        "name": f"case{i}", "duration": duration, "sim": {"timestep": 0.0005, "control_timestep": 0.001},
        "road": {"kind": "sine", "amplitude": 0.02 + 0.0002 * i, "frequency": 1.5},
        "actuator": {"kind": "hydraulic"}, "force_loop": {"kp": 0.684, "ki": 84.0, "compensation": "flow"},
        "controllers": [{"kind": "pid_afc"}]})


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--duration", type=float, default=5.0)
    args = ap.parse_args()
    t0 = time.perf_counter()
    native.load()
    print(f"native callbacks: {'on' if native.enabled() else 'OFF'} (load {time.perf_counter() - t0:.2f} s)")
    cases = [case(i, args.duration) for i in range(args.n)]
    steps = args.n * cases[0].n_control_steps * cases[0].sim.n_sub_steps
    simulate_run(case(0, 0.1))  # warm
    t0 = time.perf_counter()
    for sc in cases:
        simulate_run(sc)
    t_single = time.perf_counter() - t0
    t0 = time.perf_counter()
    simulate_batch(cases)
    t_batch = time.perf_counter() - t0
    print(f"{args.n} cases x {args.duration:g} s, {steps} physics rig-steps")
    print(f"{'single path, serial':24} {t_single:8.3f} s {steps / t_single / 1e3:9.1f} k rig-steps/s")
    print(f"{'simulate_batch':24} {t_batch:8.3f} s {steps / t_batch / 1e3:9.1f} k rig-steps/s")
    print(f"\nratio batched / single = {t_single / t_batch:.2f}   (target >= 8; aim >= 300 k rig-steps/s)")


if __name__ == "__main__":
    main()
