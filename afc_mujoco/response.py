"""``afc-mujoco response SCENARIO``: transmissibility of every run, measured and predicted.

Measured: each run of the scenario drives the MuJoCo rig (its actuator,
sensors and faults; the scenario's road replaced) over a periodic multisine
road -- lines at whole multiples of 1/``period`` between ``f_min`` and
``f_max`` [Hz], log-spaced, Schroeder phases, a constant velocity amplitude
per line (the displacement falls as 1/f, as on a real road) -- ramped in
and left to settle for ``settle`` seconds, then recorded over ``n_periods``
periods.  The H1 estimate H = P_xy / P_xx (``scipy.signal.csd`` / ``welch``,
one rectangular segment per period: a periodic input has no leakage) and the
coherence are read at the excited lines.  Road input x = z_r [m]; outputs the
true body acceleration [m/s^2], suspension deflection [m] and dynamic tyre
load F_tyre - (m_s + m_u) g [N]: magnitudes are per unit road displacement.

Predicted (``source = analytic``): the linear quarter car of
:mod:`afc_mujoco.linear` with the simulated plant's values under the run's
controller with its discrete timing (:func:`afc_mujoco.linear.sampled_loop_response`):
passive with no controller; a controller with a discrete linear policy
(``lqr``, ``hinf``) by its matrices; ``skyhook`` by its impulse responses
over the sensor channels (checked to scale linearly and to decay within the
identification window).  The AFC schemes are measured only: on the
multisine their response is not stationary (coherence 0.97-0.99 below
2 Hz), so no time-invariant model describes them.  Only with an
ideal strut without lag and an ideal measurement chain (no sensor models,
converters or faults); otherwise the run has measured curves only.

Outputs in ``--out`` (default ``runs/<scenario>_response/``), each written
atomically: ``response.csv`` (run, quantity, source, frequency_hz, magnitude,
phase_deg -- unwrapped along frequency per run, quantity and source --, coherence),
``response.png`` and ``manifest.json``.  :func:`afc_mujoco.results.load_response` reads
the folder back as python-control ``FrequencyResponseData``.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy import signal

from . import linear
from .roads import smoothstep5

__all__ = ["ResponseSettings", "Multisine", "check_settings", "measure_run", "analytic_run", "frequency_responses",
           "response_rows", "QUANTITIES", "add_cli", "cli_main"]

#: Most excited lines [40 by default]: every road sample sums a sine per line.
MAX_LINES = 1000
#: Most points of the analytic curves [300 by default].
MAX_ANALYTIC = 100_000
#: Most samples of one period used to find the road's peak displacement before the run.
_PEAK_SAMPLES = 100_000
#: The command-line option of each setting (the messages name what the user typed).
OPTION = {"f_min": "--f-min", "f_max": "--f-max", "n_lines": "--lines", "period": "--period",
          "n_periods": "--periods", "velocity": "--velocity", "settle": "settle", "ramp": "ramp",
          "n_analytic": "n_analytic"}

#: Controllers without a policy matrix whose transfer is identified by impulses.
PROBED_KINDS = ("skyhook",)

#: Quantity -> unit of its magnitude (per metre of road displacement).
QUANTITIES = {"body_acc": "(m/s^2)/m", "susp_defl": "m/m", "dynamic_tyre_load": "N/m"}


@dataclass(frozen=True)
class ResponseSettings:
    """f_min, f_max: band [Hz]; n_lines: excited lines (fewer when lines coincide
    on the 1/period grid); period: multisine period [s]; n_periods: periods
    recorded [-]; settle: time before recording [s] (includes the ramp);
    ramp: amplitude ramp-in [s]; velocity: road velocity amplitude per line
    [m/s]; n_analytic: points of the analytic curves [-]."""

    f_min: float = 0.5
    f_max: float = 20.0
    n_lines: int = 40
    period: float = 10.0
    n_periods: int = 3
    settle: float = 10.0
    ramp: float = 2.0
    velocity: float = 0.005
    n_analytic: int = 300

    def __post_init__(self):
        # One line naming the first bad setting by its command-line option (not the whole object).
        for name in ("f_min", "f_max", "period", "settle", "ramp", "velocity"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.integer, np.floating)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{OPTION[name]}: must be a finite number > 0, got {v!r}")
        for name, low, high in (("n_lines", 2, MAX_LINES), ("n_periods", 2, None), ("n_analytic", 2, MAX_ANALYTIC)):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and v >= low and (high is None or v <= high)):
                raise ValueError(f"{OPTION[name]}: must be a whole number >= {low}"
                                 + (f" and <= {high}" if high is not None else "") + f", got {v!r}")
        if not self.f_min < self.f_max:
            raise ValueError(f"--f-max: must be above --f-min = {self.f_min:g} Hz, got {self.f_max:g} Hz")
        if not self.ramp <= self.settle:
            raise ValueError(f"ramp: must be <= settle = {self.settle:g} s, got {self.ramp:g} s")

    def lines(self) -> np.ndarray:
        """Excited frequencies [Hz]: log-spaced, on the 1/period grid."""
        k = np.unique(np.round(np.geomspace(self.f_min, self.f_max, self.n_lines) * self.period))
        return k[k > 0] / self.period


class Multisine:
    """z_r(t) = e(t) Σ A_i sin(2π f_i t + φ_i), e a quintic ramp over ``ramp``
    [s]; A_i = velocity/(2π f_i) [m]; Schroeder phases φ_i = -π i (i+1)/n."""

    def __init__(self, freqs: np.ndarray, velocity: float, ramp: float):
        self.f = np.asarray(freqs, dtype=float)
        self.amp = velocity / (2.0 * math.pi * self.f)
        n = len(self.f)
        self.phase = -math.pi * np.arange(n) * (np.arange(n) + 1) / n
        self.ramp = ramp

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        z = np.zeros_like(t)
        zd, zdd = np.zeros_like(t), np.zeros_like(t)
        for a, f, p in zip(self.amp, self.f, self.phase):
            w = 2.0 * math.pi * f
            s, c = np.sin(w * t + p), np.cos(w * t + p)
            z += a * s
            zd += a * w * c
            zdd -= a * w * w * s
        e, de, dde = smoothstep5(t / self.ramp)
        de, dde = de / self.ramp, dde / self.ramp ** 2
        return e * z, de * z + e * zd, dde * z + 2.0 * de * zd + e * zdd


def check_settings(sc, settings: ResponseSettings) -> None:
    """Refuse settings the scenario's trace cannot measure, before anything runs: ScenarioError,
    one line per problem naming the option.

    The trace is sampled every ``sim.control_timestep`` dt: every line must lie below its
    Nyquist limit 1/(2 dt) (above it, it has no bin) and on the 1/period grid from one
    spacing up; a period must be a whole number of samples (one segment a period: no
    leakage); the run (settle + periods x period) at most the scenario's longest run; the
    road's peak displacement within the rig's piston travel (as a scenario's road).
    """
    from .errors import ScenarioError
    from .scenario import MAX_CONTROL_STEPS, MAX_ROAD_DISPLACEMENT
    dt = sc.sim.control_timestep
    nyquist = 0.5 / dt
    errors = []
    spacing = 1.0 / settings.period
    samples = settings.period / dt
    steps = (settings.settle + settings.n_periods * settings.period) / dt
    if abs(samples - round(samples)) > 1e-9 * samples:
        errors.append(f"--period: {settings.period:g} s is not a whole number of trace samples "
                      f"(sim.control_timestep = {dt:g} s)")
    if steps > MAX_CONTROL_STEPS:
        errors.append(f"--period, --periods: settle + periods × period = {settings.settle:g} + "
                      f"{settings.n_periods} × {settings.period:g} s is {steps:.3g} control steps of {dt:g} s; "
                      f"at most {MAX_CONTROL_STEPS:.0e} per run (the trace is kept in memory)")
    if settings.f_max >= nyquist:
        errors.append(f"--f-max: {settings.f_max:g} Hz is not below the Nyquist limit of the trace, {nyquist:g} Hz "
                      f"(1 / (2 × sim.control_timestep), sim.control_timestep = {dt:g} s)")
    if settings.f_min < spacing * (1.0 - 1e-9):
        errors.append(f"--f-min: {settings.f_min:g} Hz is below the line spacing 1 / --period = {spacing:g} Hz "
                      f"(a longer --period resolves lower lines)")
    if errors:
        raise ScenarioError(errors)
    lines = settings.lines()
    if lines[-1] >= nyquist:
        raise ScenarioError([f"--f-max: {settings.f_max:g} Hz rounds to a line at {lines[-1]:g} Hz on the "
                             f"1 / --period grid, not below the Nyquist limit of the trace, {nyquist:g} Hz"])
    if len(lines) < 2:
        raise ScenarioError([f"--f-min, --f-max: only one line of the 1 / --period = {spacing:g} Hz grid between "
                             f"{settings.f_min:g} and {settings.f_max:g} Hz; widen the band or lengthen --period"])
    road = Multisine(lines, settings.velocity, settings.ramp)
    if float(np.sum(road.amp)) > MAX_ROAD_DISPLACEMENT:   # the bound may be loose: look at one period
        t = settings.ramp + np.linspace(0.0, settings.period, min(int(round(samples)), _PEAK_SAMPLES),
                                        endpoint=False)
        peak = float(np.max(np.abs(road(t)[0])))
        if peak > MAX_ROAD_DISPLACEMENT:
            errors.append(f"--velocity: {settings.velocity:g} m/s per line drives the road to {peak:.3g} m; the "
                          f"rig's piston moves at most {MAX_ROAD_DISPLACEMENT} m (lower --velocity or raise --f-min)")
    if errors:
        raise ScenarioError(errors)


def _scenario_for(sc, settings: ResponseSettings):
    # The same scenario for the length of the measurement (the road is replaced).
    return sc.model_copy(update={"duration": settings.settle + settings.n_periods * settings.period})


def measure_run(sc, run, settings: ResponseSettings = ResponseSettings()) -> dict:
    """Measured response of one run on the rig: ``{"frequency_hz", "<quantity>":
    complex H, "coherence_<quantity>", "env"}`` (see the module text)."""
    from .env import make_env, resolve_run
    from .simulation import USER_ERRORS, SimulationError, controller_failure, controller_force
    check_settings(sc, settings)
    sc = _scenario_for(sc, settings)
    lines = settings.lines()
    index = resolve_run(sc, run)
    env = make_env(sc, index, action="command", road=Multisine(lines, settings.velocity, settings.ramp))
    controller, loop = env.controller, env.force_loop
    k, dt = 0, sc.sim.control_timestep
    try:      # a user controller that raises or returns no real number: its run ends (exit 3), as in `run`
        controller.reset()
    except USER_ERRORS as exc:
        raise controller_failure(sc, env.run_name, sc.controllers[index].kind, 0, dt, exc) from exc
    if loop is not None:
        loop.reset()
    ts = env.reset()
    t = 0.0
    while not ts.last():
        t = float(ts.observation["t"])   # the start of the step taken now
        try:
            f = controller(ts.observation)
            if not isinstance(f, float):
                f = controller_force(f)
        except USER_ERRORS as exc:
            raise controller_failure(sc, env.run_name, sc.controllers[index].kind, k, dt, exc) from exc
        ts = env.step([loop(f, ts.observation) if loop is not None else f])
        k += 1
    if env.ended_by != "time":   # a diverged run, as `run` reports it (the CLI: exit 3)
        raise SimulationError(f"scenario {sc.name!r}, run {env.run_name!r}: the response run {env.ended_by} in the "
                              f"control step from t = {t:.4f} s on the multisine road (--velocity "
                              f"{settings.velocity:g} m/s per line)")
    cols = env.task.columns(env.physics, np.zeros(env.n_steps + 1))
    start = int(round(settings.settle / dt))
    seg = int(round(settings.period / dt))
    x = cols["z_r"][start:start + settings.n_periods * seg]
    ys = {"body_acc": cols["body_acc"], "susp_defl": cols["susp_defl"],
          "dynamic_tyre_load": cols["tyre_force"] - env.physics.rig.static_tyre_load}
    idx = np.round(lines * settings.period).astype(int)
    kw = dict(fs=1.0 / dt, window="boxcar", nperseg=seg, noverlap=0, detrend=False)
    _, pxx = signal.welch(x, **kw)
    out = {"frequency_hz": lines, "env": env}
    for q, y in ys.items():
        y = y[start:start + settings.n_periods * seg]
        _, pxy = signal.csd(x, y, **kw)
        _, pyy = signal.welch(y, **kw)
        out[q] = pxy[idx] / pxx[idx]
        out[f"coherence_{q}"] = np.abs(pxy[idx]) ** 2 / (pxx[idx] * pyy[idx])
    return out


def _probe_gain(controller, dt: float, n: int):
    """The controller's transfer from each sensor channel to its command,
    from impulse responses of length n; None when it is not linear (a doubled
    impulse does not double the response) or does not decay within n."""
    chans = linear.LOOP_CHANNELS
    base = {k: 0.0 for k in ("t",) + chans}

    def response(channel, size):
        controller.reset()
        h = np.empty(n)
        for k in range(n):
            obs = dict(base, t=k * dt)
            if k == 0 and channel is not None:
                obs[channel] = size
            h[k] = controller(obs)
        return h

    zero = response(None, 0.0)
    hs = []
    for c in chans:
        h1 = (response(c, 1e-3) - zero) / 1e-3
        h2 = (response(c, 2e-3) - zero) / 2e-3
        scale = max(np.max(np.abs(h1)), 1e-300)
        if np.max(np.abs(h1 - h2)) > 1e-6 * scale + 1e-9 or np.max(np.abs(h1[-n // 10:])) > 1e-6 * scale:
            return None
        hs.append(h1)
    H = np.array(hs)                                   # channels x n
    k = np.arange(n)
    return lambda z: np.array([H @ zi ** (-k.astype(float)) for zi in z])


def _policy_gain(policy):
    Ac, Bc, Cc, Dc = policy.Ac, policy.Bc, policy.Cc, policy.Dc
    cols = [linear.LOOP_CHANNELS.index(c) for c in policy.channels]
    eye = np.eye(Ac.shape[0])

    def gain(z):
        out = np.zeros((len(z), len(linear.LOOP_CHANNELS)), dtype=complex)
        for i, zi in enumerate(z):
            out[i, cols] = (Cc @ np.linalg.solve(zi * eye - Ac, Bc) + Dc)[0]
        return out
    return gain


def analytic_run(sc, run, freqs: np.ndarray, probe_seconds: float = 40.0, controller=None) -> dict | None:
    """Predicted response of one run at ``freqs`` [Hz] (complex, same keys as
    :func:`measure_run`), or None where no linear model applies.
    probe_seconds: impulse-response window [s]; controller: the run's
    controller if already built (its design is reused)."""
    from .build import make_run_controller, run_parts
    from .controllers import CONTROLLERS
    from .env import resolve_run
    from .rig import RigParams
    from .sensors import needs_model
    i = resolve_run(sc, run)
    cfg = sc.controllers[i]
    cls = CONTROLLERS[cfg.kind]
    if cls.needs_actuator and not (sc.actuator.kind == "ideal" and getattr(sc.actuator, "tau", 0.0) == 0.0):
        return None
    if sc.faults or needs_model(sc.sensors, sc.daq):
        return None
    rig = RigParams.from_model(run_parts(sc, cfg)[0])
    q = linear.QuarterCar(rig.sprung_mass, rig.unsprung_mass, rig.k_s, rig.b_s, rig.k_t)
    dt = sc.sim.control_timestep
    gain = None
    if cls.needs_actuator:
        controller = controller if controller is not None else make_run_controller(sc, cfg)
        policy = getattr(controller, "policy", None)
        if policy is not None and hasattr(policy, "Ac"):
            gain = _policy_gain(policy)
        elif cfg.kind in PROBED_KINDS:
            gain = _probe_gain(controller, dt, int(round(probe_seconds / dt)))
        if gain is None:
            return None
    r = linear.sampled_loop_response(q, dt, freqs, gain)
    return {"frequency_hz": np.asarray(freqs, float), "body_acc": r["body_acc"], "susp_defl": r["susp_defl"],
            "dynamic_tyre_load": -q.k_t * r["tyre_defl"]}


def frequency_responses(sc, settings: ResponseSettings = ResponseSettings(), runs=None) -> dict:
    """``{run: {"measured": ..., "analytic": ... or None}}`` for the runs named
    (default: all) of a validated scenario."""
    out = {}
    for name in runs or sc.run_names():
        measured = measure_run(sc, name, settings)
        env = measured.pop("env")
        f = np.geomspace(settings.f_min, settings.f_max, settings.n_analytic)
        out[name] = {"measured": measured, "analytic": analytic_run(sc, name, f, controller=env.controller)}
    return out


def phase_deg(h) -> np.ndarray:
    """Phase [deg] of a response along its (rising) frequencies, unwrapped (``numpy.unwrap``):
    consecutive values differ by less than 180 deg, so a curve has no wrap line."""
    return np.degrees(np.unwrap(np.angle(np.asarray(h))))


def _aligned(phase: np.ndarray, f: np.ndarray, ref: np.ndarray | None, f_ref: np.ndarray | None) -> np.ndarray:
    """``phase`` shifted by whole turns to agree with ``ref`` at ref's first frequency: unwrapping
    from a first phase at ±180 deg (the body acceleration at low frequency) may start a turn apart."""
    if ref is None or not len(ref) or not len(phase):
        return phase
    return phase - 360.0 * np.round((np.interp(f_ref[0], f, phase) - ref[0]) / 360.0)


def response_rows(responses: dict) -> list[list]:
    """Rows of response.csv (run, quantity, source, frequency_hz, magnitude, phase_deg, coherence)."""
    rows = []
    for run, both in responses.items():
        for source in ("measured", "analytic"):
            r = both[source]
            if r is None:
                continue
            for q in QUANTITIES:
                coh = r.get(f"coherence_{q}")
                phase = phase_deg(r[q])
                if source == "analytic" and both["measured"] is not None:
                    m = both["measured"]
                    phase = _aligned(phase, r["frequency_hz"], phase_deg(m[q]), m["frequency_hz"])
                for j, (f, h) in enumerate(zip(r["frequency_hz"], r[q])):
                    rows.append([run, q, source, float(f), float(abs(h)), float(phase[j]),
                                 None if coh is None else float(coh[j])])
    return rows


def response_figure(responses: dict, title: str) -> bytes:
    """Bode-style PNG: magnitude (log-log) and phase of each quantity, one colour per run."""
    from .fileio import png_bytes, pyplot
    plt = pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(13, 7), sharex=True, constrained_layout=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (run, both) in enumerate(responses.items()):
        c = colours[i % len(colours)]
        for j, (q, unit) in enumerate(QUANTITIES.items()):
            m, a = both["measured"], both["analytic"]
            axes[0, j].loglog(m["frequency_hz"], np.abs(m[q]), "o", ms=3, color=c, label=f"{run} (measured)")
            axes[1, j].semilogx(m["frequency_hz"], phase_deg(m[q]), "o", ms=3, color=c)
            if a is not None:
                axes[0, j].loglog(a["frequency_hz"], np.abs(a[q]), "-", lw=1, color=c, label=f"{run} (linear model)")
                axes[1, j].semilogx(a["frequency_hz"], _aligned(phase_deg(a[q]), a["frequency_hz"], phase_deg(m[q]),
                                                                m["frequency_hz"]), "-", lw=1, color=c)
            axes[0, j].set_title(q.replace("_", " "))
            axes[0, j].set_ylabel(f"|H| [{unit}]")
            axes[1, j].set_ylabel("phase [deg]")
            axes[1, j].set_xlabel("frequency [Hz]")
    for ax in axes.flat:
        ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="lower left")
    fig.suptitle(f"{title}: transmissibility from road displacement (markers: rig, lines: linear model)",
                 fontsize=10, wrap=True)
    return png_bytes(fig)


def write_response(sc, responses: dict, settings: ResponseSettings, out: Path, wall_time: float) -> list[Path]:
    """response.csv, response.png and manifest.json: the folder ``out`` put in place whole."""
    from .fileio import csv_text, json_text, versions
    from .staging import write_folder
    from .scenario import scenario_hash
    from .build import rig_manifest
    header = ["run", "quantity", "source", "frequency_hz", "magnitude", "phase_deg", "coherence"]
    manifest = {"command": "response", "scenario": sc.name, "scenario_file": sc.source, "scenario_sha256": scenario_hash(sc),
                "settings": asdict(settings), "lines_hz": [float(f) for f in settings.lines()],
                "units": QUANTITIES, "analytic": {k: v["analytic"] is not None for k, v in responses.items()},
                "wall_time_s": round(wall_time, 3), "versions": versions(),
                **rig_manifest(sc)}   # the compiled rig's values (SI) and units
    return write_folder(out, {"response.csv": csv_text(header, response_rows(responses)),
                              "response.png": response_figure(responses, sc.name),
                              "manifest.json": json_text(manifest)}, "response")


def add_cli(subparsers) -> None:
    """Add the ``response`` subcommand to an argparse subparsers object."""
    d = ResponseSettings()
    from .commands import STUDY_COMMANDS
    p = subparsers.add_parser("response", help=STUDY_COMMANDS["response"].help,
                              description="Transmissibility of body acceleration, suspension deflection and "
                                          "dynamic tyre load from road displacement, per run: "
                                          "response.csv, response.png, manifest.json.")
    p.add_argument("scenario", help="scenario file or shipped name")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key (repeatable)")
    p.add_argument("--out", type=Path, help="output folder [runs/<scenario>_response/]")
    p.add_argument("--runs", help="comma-separated run names [all]")
    p.add_argument("--f-min", type=float, default=d.f_min, help=f"lowest line [Hz] [{d.f_min}]")
    p.add_argument("--f-max", type=float, default=d.f_max, help=f"highest line [Hz] [{d.f_max}]")
    p.add_argument("--lines", type=int, default=d.n_lines, help=f"number of lines [{d.n_lines}]")
    p.add_argument("--period", type=float, default=d.period, help=f"multisine period [s] [{d.period}]")
    p.add_argument("--periods", type=int, default=d.n_periods, help=f"periods recorded [{d.n_periods}]")
    p.add_argument("--velocity", type=float, default=d.velocity,
                   help=f"road velocity amplitude per line [m/s] [{d.velocity}]")
    p.set_defaults(func=cli_main)


def cli_main(args: argparse.Namespace) -> int:
    """Run ``afc-mujoco response``; bad input raises ScenarioError (the CLI prints it, exit 2)."""
    from .env import resolve_scenario
    from .errors import ScenarioError
    sc = resolve_scenario(args.scenario, args.overrides)
    if sc.rig.half_car:
        raise ScenarioError([f"{sc.source}: rig.kind: the frequency response is measured on the quarter car; for "
                             f"the half car's, see afc_mujoco.halfcar.linear.frequency_response"])
    try:
        settings = ResponseSettings(f_min=args.f_min, f_max=args.f_max, n_lines=args.lines, period=args.period,
                                    n_periods=args.periods, velocity=args.velocity)
    except ValueError as exc:
        raise ScenarioError([str(exc)]) from None
    check_settings(sc, settings)
    runs = args.runs.split(",") if args.runs else None
    unknown = [r for r in runs or [] if r not in sc.run_names()]
    if unknown:
        raise ScenarioError([f"--runs: unknown run(s) {unknown}; runs: {', '.join(sc.run_names())}"])
    out = args.out if args.out is not None else Path("runs") / f"{sc.name}_response"
    from .staging import check_out_dir
    check_out_dir(out, "response")
    t0 = time.perf_counter()
    responses = frequency_responses(sc, settings, runs)
    files = write_response(sc, responses, settings, out, time.perf_counter() - t0)
    for run, both in responses.items():
        m = both["measured"]
        i = int(np.argmax(np.abs(m["body_acc"])))
        print(f"{run:>16}: peak body acceleration {abs(m['body_acc'][i]):.4g} (m/s^2)/m at "
              f"{m['frequency_hz'][i]:.3g} Hz; min coherence {min(np.min(m[f'coherence_{q}']) for q in QUANTITIES):.4f}"
              f"; linear model: {'yes' if both['analytic'] is not None else 'none'}")
    print(f"wrote {len(files)} files to {out}/")
    return 0
