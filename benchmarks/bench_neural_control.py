"""Benchmark: per-control-step cost of the neural and shaped AFC schemes (seed chs. 3, 6, 7).

For each scheme the controller object is called in a loop over *recorded* observations
(the scheme's own run of its shipped scenario, first ``--seconds`` of it) and timed per
call, against a naive baseline in the same run:

  * fnafc  vs flafc        (the same FL + AFC with a constant mass: the network's cost)
  * sanafc vs skyhook_afc  (PID + skyhook + AFC without networks: the two LM updates + RLS)
  * afcis  vs pid_afc      (PID + AFC without the shaper)

and, the target of issue 6, the on-line LM update of *both* SANAFC networks per control
step (``OnlineLM.step`` of NN1 and NN2 on the recorded inputs) against the textbook numpy
update (forward, analytic Jacobian, dense (JᵀJ + μI)⁻¹Jᵀe solve) -- target <= 50 µs.

    python benchmarks/bench_neural_control.py [--repeat 5] [--seconds 3]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402

from afc_mujoco import assets  # noqa: E402
from afc_mujoco.build import run_parts  # noqa: E402
from afc_mujoco.controllers import make_controller  # noqa: E402
from afc_mujoco.intelligent import MLP, Normaliser, dense_lm_step  # noqa: E402
from afc_mujoco.scenario import load_scenario  # noqa: E402
from afc_mujoco.simulation import simulate_run  # noqa: E402

LM_TARGET_US = 50.0
SEED = assets.scenarios_dir() / "seed"
SCHEMES = (  # (scheme run, its scenario, baseline kind, baseline params)
    ("fnafc", "ch3_fig8_12_three_bumps_hydraulic.toml", "flafc", None),
    ("sanafc", "ch7_sanafc_fig11_sine_1p5hz_3p5cm_pneumatic.toml", "skyhook_afc", {}),
    ("afcis_zvd", "ch6_fig5_bang_bang_8cm_hydraulic.toml", "pid_afc", {"afc": {"monitor": False}}),
)


def recorded_observations(scenario, run: str, seconds: float):
    """Observations of ``run`` rebuilt from its timeseries (wheel_acc from z_u)."""
    sc = load_scenario(SEED / scenario, [f"duration={seconds}"])
    i = sc.run_names().index(run)
    ctrl = sc.controllers[i]
    ts = simulate_run(sc, i).timeseries
    dt = sc.sim.control_timestep
    wheel_acc = np.gradient(np.gradient(ts["z_u"], dt), dt)
    obs = [{"t": float(t), "body_acc": float(a), "wheel_acc": float(w), "susp_defl": float(x),
            "body_disp": float(z), "road_disp": float(r), "f_act": float(f)}
           for t, a, w, x, z, r, f in zip(ts["t"], ts["body_acc"], wheel_acc, ts["susp_defl"], ts["z_s"],
                                          ts["z_r"], ts["f_act"])]
    return sc, ctrl, obs


def per_step_us(controller, obs, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        controller.reset()
        t0 = time.perf_counter()
        for o in obs:
            controller(o)
        best = min(best, time.perf_counter() - t0)
    return best / len(obs) * 1e6


def lm_pair_us(sanafc, obs, repeat: int) -> tuple[float, float]:
    """(OnlineLM, naive numpy) µs per control step for the updates of NN1 and NN2."""
    a = [o["body_acc"] for o in obs]
    f = [o["f_act"] for o in obs]
    target_m = 170.0
    best = float("inf")
    for _ in range(repeat):
        sanafc.reset()
        lm1, lm2 = sanafc.lm1, sanafc.lm2
        t0 = time.perf_counter()
        fd = 0.0
        for ak, fk in zip(a, f):
            lm2.step(fk, fd)
            lm1.step(ak, target_m)
            fd = fk
        best = min(best, time.perf_counter() - t0)
    fast = best / len(a) * 1e6

    def naive(net: MLP, x: float, y: float, mu: float = 1.0):
        xv = np.array([x])
        yv = net.forward(xv)[0]
        J = net.jacobian(xv, unit=True)
        net.w = net.w + dense_lm_step(J, [(y - yv) / net.out_norm.half[0]], mu)

    rng = np.random.default_rng(0)
    n1 = MLP((1, 3, 1), rng, in_norm=Normaliser(-20.0, 20.0), out_norm=Normaliser(34.0, 306.0))
    n2 = MLP((1, 3, 1), rng, in_norm=Normaliser(-300.0, 300.0), out_norm=Normaliser(-1000.0, 1000.0))
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fd = 0.0
        for ak, fk in zip(a, f):
            naive(n2, fk, fd, 20.0)
            naive(n1, ak, target_m)
            fd = fk
        best = min(best, time.perf_counter() - t0)
    return fast, best / len(a) * 1e6


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5, help="best of N passes [5]")
    ap.add_argument("--seconds", type=float, default=3.0, help="recorded observations per scheme [s] [3]")
    args = ap.parse_args()

    print(f"{'scheme':<12} {'µs/step':>9}   {'baseline':<12} {'µs/step':>9}   {'ratio':>6}")
    sanafc = None
    for run, scenario, base_kind, base_params in SCHEMES:
        sc, ctrl, obs = recorded_observations(scenario, run, args.seconds)
        _, _, scheme, _ = run_parts(sc, ctrl)   # the controller exactly as a run builds it
        params = ctrl.model_dump(exclude={"kind", "name"})
        if base_params is None:        # flafc: the same FL and AFC settings, constant mass
            base_params = {"fl": params["fl"], "afc": params["afc"]}
        baseline = make_controller(base_kind, base_params, scheme.context)
        t_s = per_step_us(scheme, obs, args.repeat)
        t_b = per_step_us(baseline, obs, args.repeat)
        print(f"{run:<12} {t_s:9.1f}   {base_kind:<12} {t_b:9.1f}   {t_s / t_b:6.2f}")
        if ctrl.kind == "sanafc":
            sanafc, sanafc_obs = scheme, obs
    fast, naive = lm_pair_us(sanafc, sanafc_obs, args.repeat)
    ok = "PASS" if fast <= LM_TARGET_US else "FAIL"
    print(f"\nSANAFC on-line LM, NN1 + NN2 per control step: {fast:.1f} µs (OnlineLM, Sherman-Morrison) "
          f"vs {naive:.1f} µs (numpy dense solve), x{naive / fast:.1f}; target <= {LM_TARGET_US:.0f} µs: {ok}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
