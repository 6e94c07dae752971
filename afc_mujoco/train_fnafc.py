r"""Off-line training of FNAFC's 2-3-1 mass network on data recorded on the rig (seed ch. 3).

    afc-mujoco train-fnafc scenarios/seed/ch3_fnafc_training_data.toml \
        --out scenarios/seed/data/fnafc_weights.json
    python -m afc_mujoco.train_fnafc ...            # the same without the CLI wiring

Protocol:

1. **Record.**  Run one run of a scenario (``--run``, default: the only run, which must be
   the FL outer loop, ``kind = "fl"``, with the FNAFC's FL gains; AFC off) and keep the
   sensor readings of every control step: load cell F_a' [N], body accelerometer a'
   [m/s^2], body LVDT z_s [m], suspension LVDT x [m].  The shipped training scenario
   drives the rig over a bump train *other* than the evaluation road (other heights and
   order), so the network is not fitted on the road it is judged on.

2. **Target** (measurable: load cell and accelerometer only).  The mass that minimises
   the AFC residual Q' = F_a' - M a' in least squares over a centred window of
   ``window`` seconds::

       M*_k = sum_w F_a' a' / sum_w a'^2          (w: samples k - W/2 .. k + W/2)

   kept where the window is excited (RMS of a' >= ``min_acc``, default 0.05 m/s^2;
   elsewhere M* is undefined: at rest Q' = 0 for every M).  This is *not* the body's
   physical mass: it is the mass that attributes as much of the measured strut force to
   the body's acceleration as the data allow, so it is smaller than m_s wherever the
   suspension's own forces act with the strut (they are in Q).  For comparison the
   command also fits the body's full equation of motion F_a' = m a' + k x + b x' + c
   (x' the LVDT rate) and writes that physical mass into the file's ``meta``
   (``body_equation_mass``: 289.9 kg for the shipped alleyne_hedrick data, m_s = 290 kg;
   the residual target of the same data spans 22-101 kg, median 66 kg).
   In the AFC loop M' < m_s multiplies the outer loop's force by m_s/M' (see
   :mod:`afc_mujoco.controllers.afc`), so the residual target makes FNAFC's FL act
   harder than FL alone (about x4.5 here) -- the seed's ch. 5 estimator range (0-100 kg
   for a 290 kg body) points the same way.  With the physical mass instead, AFC would
   replace the passive suspension by the FL law alone, which is softer than passive + FL:
   FNAFC would then lose to FL on suspension deflection (measured -66 % on the shipped
   road with M' = m_s).  A 2-input network cannot follow the windowed target closely
   (fit RMS 18 kg of a 22-101 kg target): the estimate it runs with is a smooth function
   of (z_s, e) around ~65 kg (the seed's Fig. 8, ``mass_estimate``).

3. **Train** (seed eq. 5, sign corrected): inputs (z_s, e = -x) and target M*, every
   ``stride``-th sample, normalised to [-1, 1] by the data's ranges (inputs: +-1.2 x the
   largest magnitude; output: the target's range widened by 10 %), full-batch
   back-propagation with momentum from weights drawn with ``numpy.random.default_rng(seed)``
   (:func:`afc_mujoco.intelligent.neural.train_bp`).

4. **Write** the network with :meth:`MLP.save` (atomic), its ``meta`` holding the
   command, scenario file and sha256, seed, window, epochs, final loss, the target's
   statistics and the body-equation check.

Same scenario, seed and options give a bit-identical file.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

import numpy as np

__all__ = ["residual_mass_target", "body_equation_mass", "training_set", "train", "add_cli", "cli_main",
           "DEFAULTS"]

#: Default options of the training command.
DEFAULTS = {"window": 0.2, "min_acc": 0.05, "stride": 5, "epochs": 4000, "lr": 0.1, "momentum": 0.9, "seed": 0}


def _window_sums(x: np.ndarray, n: int) -> np.ndarray:
    """Sum of x over a centred window of n samples (truncated at the ends)."""
    c = np.concatenate([[0.0], np.cumsum(x)])
    k = np.arange(x.size)
    lo = np.clip(k - n // 2, 0, x.size)
    hi = np.clip(k + n // 2 + 1, 0, x.size)
    return c[hi] - c[lo], hi - lo


def residual_mass_target(f_act: np.ndarray, body_acc: np.ndarray, dt: float, window: float,
                         min_acc: float) -> np.ndarray:
    """M*_k = argmin_M sum_w (F_a' - M a')^2 over a centred window [kg]; NaN where unexcited.

    f_act [N], body_acc [m/s^2] sampled at dt [s]; window [s]; min_acc: RMS of a' in the
    window below which the sample has no target [m/s^2].
    """
    n = max(1, int(round(window / dt)))
    fa, cnt = _window_sums(np.asarray(f_act, float) * np.asarray(body_acc, float), n)
    aa, _ = _window_sums(np.asarray(body_acc, float) ** 2, n)
    ok = aa >= cnt * min_acc ** 2
    out = np.full(fa.shape, np.nan)
    out[ok] = fa[ok] / aa[ok]
    return out


def body_equation_mass(ts: dict, dt: float) -> dict:
    """Least-squares fit of F_a' = m a' + k x + b x' + c over the record (a physical check).

    x' by central differences of the suspension LVDT.  Returns m [kg], k [N/m], b [N s/m],
    c [N] and the fit's relative RMS residual.
    """
    a, x, fa = ts["body_acc"], ts["susp_defl"], ts["f_act"]
    xd = np.gradient(x, dt)
    A = np.column_stack([a, x, xd, np.ones_like(a)])
    th, *_ = np.linalg.lstsq(A, fa, rcond=None)
    res = fa - A @ th
    rel = float(np.sqrt(np.mean(res ** 2)) / max(np.sqrt(np.mean(fa ** 2)), 1e-12))
    return {"m": float(th[0]), "k": float(th[1]), "b": float(th[2]), "c": float(th[3]), "rel_rms_residual": rel}


def training_set(ts: dict, dt: float, window: float, min_acc: float, stride: int):
    """(X, Y): inputs (z_s [m], e = -susp_defl [m]) and targets M* [kg] of the excited samples."""
    target = residual_mass_target(ts["f_act"], ts["body_acc"], dt, window, min_acc)
    idx = np.arange(0, target.size, max(1, int(stride)))
    idx = idx[np.isfinite(target[idx])]
    X = np.column_stack([ts["z_s"][idx], -ts["susp_defl"][idx]])
    return X, target[idx, None]


def train(scenario: str | Path, out: str | Path, *, run: str | None = None, overrides: list[str] | None = None,
          window: float = DEFAULTS["window"], min_acc: float = DEFAULTS["min_acc"],
          stride: int = DEFAULTS["stride"], epochs: int = DEFAULTS["epochs"], lr: float = DEFAULTS["lr"],
          momentum: float = DEFAULTS["momentum"], seed: int = DEFAULTS["seed"], command: str | None = None):
    """Record, build the target, train, write the weight file.  Returns (MLP, meta)."""
    from .intelligent.neural import MLP, Normaliser, train_bp
    from .errors import ScenarioError
    from .scenario import load_scenario, scenario_hash
    from .simulation import simulate_run

    from .staging import check_out_file
    sc = load_scenario(scenario, overrides or [])
    out = check_out_file(out)
    names = sc.run_names()
    if run is None:
        if len(names) != 1:
            raise ScenarioError([f"{scenario}: several runs ({', '.join(names)}): choose one with --run"])
        run = names[0]
    if run not in names:
        raise ScenarioError([f"{scenario}: no run {run!r}; runs: {', '.join(names)}"])
    index = names.index(run)
    if sc.controllers[index].kind != "fl":
        raise ScenarioError([f"{scenario}: run {run!r} is {sc.controllers[index].kind!r}; the training "
                             f"data come from the FL outer loop alone (kind = \"fl\")"])
    if not (window > 0 and min_acc >= 0 and stride >= 1 and epochs >= 1 and lr > 0 and 0 <= momentum < 1):
        raise ScenarioError([f"{scenario}: need window > 0, min_acc >= 0, stride >= 1, epochs >= 1, "
                             f"lr > 0, 0 <= momentum < 1"])
    dt = sc.sim.control_timestep
    ts = simulate_run(sc, index).timeseries
    X, Y = training_set(ts, dt, window, min_acc, stride)
    if len(Y) < 20:
        raise ScenarioError([f"{scenario}: only {len(Y)} excited samples (min_acc {min_acc} m/s^2): "
                             f"the run does not excite the body enough to train on"])
    span = 1.2 * np.max(np.abs(X), axis=0)
    lo, hi = float(Y.min()), float(Y.max())
    pad = 0.05 * max(hi - lo, 1e-3 * max(abs(hi), 1.0))
    rng = np.random.default_rng(seed)
    net = MLP((2, 3, 1), rng, in_norm=Normaliser(-span, span), out_norm=Normaliser(lo - pad, hi + pad))
    history = train_bp(net, X, Y, epochs=epochs, lr=lr, momentum=momentum)
    pred = net.forward(X)[:, 0]
    check = body_equation_mass(ts, dt)
    meta = {
        "command": command or "afc_mujoco.train_fnafc.train",
        "scenario": Path(scenario).name, "scenario_sha256": scenario_hash(sc), "run": run,
        "overrides": list(overrides or []), "seed": seed, "window_s": window, "min_acc_m_s2": min_acc,
        "stride": stride, "epochs": epochs, "lr": lr, "momentum": momentum,
        "n_samples": int(len(Y)), "final_loss": float(history[-1]),
        "target": "argmin_M sum_window (F_a - M a)^2 (the AFC residual), see afc_mujoco/train_fnafc.py",
        "target_kg": {"min": lo, "median": float(np.median(Y)), "max": hi},
        "fit_rms_kg": float(np.sqrt(np.mean((pred - Y[:, 0]) ** 2))),
        "body_equation_mass": check,
        "fl": sc.controllers[index].model_dump(exclude={"kind", "name"}),
        "inputs": ["body_disp [m]", "e = -susp_defl [m]"], "output": "mass_estimate [kg]",
    }
    from .staging import write_file
    write_file(out, net.to_json(meta))
    return net, meta


# ---- command line ----------------------------------------------------------------------


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario whose FL run records the training data")
    p.add_argument("--out", type=Path, help="weight file to write (JSON) [runs/<scenario>_fnafc/fnafc_weights.json]")
    p.add_argument("--run", help="run to record (default: the scenario's only run)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key (repeatable)")
    p.add_argument("--window", type=float, default=DEFAULTS["window"], help="target window [s] [0.2]")
    p.add_argument("--min-acc", type=float, default=DEFAULTS["min_acc"],
                   help="excitation threshold, RMS body acceleration in the window [m/s^2] [0.05]")
    p.add_argument("--stride", type=int, default=DEFAULTS["stride"], help="use every n-th sample [5]")
    p.add_argument("--epochs", type=int, default=DEFAULTS["epochs"], help="back-propagation epochs [4000]")
    p.add_argument("--lr", type=float, default=DEFAULTS["lr"], help="learning rate [0.1]")
    p.add_argument("--momentum", type=float, default=DEFAULTS["momentum"], help="momentum [0.9]")
    p.add_argument("--seed", type=int, default=DEFAULTS["seed"], help="seed of the initial weights [0]")


def add_cli(subparsers) -> argparse.ArgumentParser:
    """Register ``train-fnafc`` on an argparse subparsers object (the lead's CLI)."""
    from .commands import STUDY_COMMANDS
    p = subparsers.add_parser("train-fnafc", help=STUDY_COMMANDS["train-fnafc"].help)
    _arguments(p)
    p.set_defaults(func=cli_main)
    return p


def cli_main(args) -> int:
    """Run the training from parsed arguments; prints a summary.  ScenarioError for bad input."""
    if args.out is None:
        args.out = Path("runs") / f"{Path(args.scenario).stem}_fnafc" / "fnafc_weights.json"
    argv = ["afc-mujoco", "train-fnafc", str(args.scenario), "--out", str(args.out)]
    for flag in ("run", "window", "min_acc", "stride", "epochs", "lr", "momentum", "seed"):
        v = getattr(args, flag)
        if v is not None and v != DEFAULTS.get(flag):
            argv += [f"--{flag.replace('_', '-')}", str(v)]
    for o in args.overrides:
        argv += ["--set", o]
    net, meta = train(args.scenario, args.out, run=args.run, overrides=args.overrides, window=args.window,
                      min_acc=args.min_acc, stride=args.stride, epochs=args.epochs, lr=args.lr,
                      momentum=args.momentum, seed=args.seed, command=shlex.join(argv))
    t = meta["target_kg"]
    print(f"trained 2-3-1 on {meta['n_samples']} samples: target M* {t['min']:.1f} .. {t['max']:.1f} kg "
          f"(median {t['median']:.1f}), fit RMS {meta['fit_rms_kg']:.2f} kg, loss {meta['final_loss']:.3g}; "
          f"body-equation mass {meta['body_equation_mass']['m']:.1f} kg")
    print(f"wrote {args.out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m afc_mujoco.train_fnafc ARGS``: the ``afc-mujoco train-fnafc`` options, exit 2 on bad input."""
    import os
    os.environ.setdefault("MUJOCO_GL", "disable")
    p = argparse.ArgumentParser(prog="python -m afc_mujoco.train_fnafc", description=__doc__.split("\n")[0])
    _arguments(p)
    args = p.parse_args(argv)
    from .errors import ScenarioError
    try:
        return cli_main(args)
    except ScenarioError as exc:
        for line in exc.messages:
            print(f"error: {line}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
