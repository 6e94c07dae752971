"""Headless rerun recordings of a scenario: the 3D rig and the time series.

Layout of one ``recording.rrd`` (one entity path per run, so every scheme of a
comparison sits side by side)::

    /rig/<run>/...                 3D geometry of the rig, moved by the trace
    /rig/<run>/road_ahead          the next second of road, laid out along x from the wheel
    /plots/<quantity>/<run>        body_disp, susp_defl, body_acc, tyre_defl,
                                   f_act, f_cmd (+ controller signals)

The default blueprint (built by :func:`blueprint`) puts the 3D view beside
time-series panels of the four responses and the forces.  Geometry and styling
are logged once as static; values go through ``send_columns`` in bulk (per-step
``log`` costs ~300 us, bulk columns are ~300x cheaper).  A private
``RecordingStream`` is used, never the global one.  The file is written under an
unpredictable temporary name that did not exist before, and renamed when
complete; a failed or interrupted write removes it.

Open it with ``rerun runs/<name>/recording.rrd`` (the viewer of rerun-sdk
==0.41.0, the version pinned and recorded in the manifest).
"""

from __future__ import annotations

import errno
import os
import secrets
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .palette import colours as _palette_colours
from .rig.contract import BODY, PISTON, WHEEL

__all__ = ["write_recording", "blueprint", "run_colours", "PANELS"]

#: Time-series panels of the default blueprint: (quantity, title with unit).  Short: a panel of the
#: grid is ~1/3 of the window wide and the viewer cuts a longer title ("Sprung mass displacement z_").
PANELS = (
    ("body_disp", "Body z_s [m]"),
    ("susp_defl", "Susp. z_s-z_u [m]"),
    ("body_acc", "Body acc. [m/s²]"),
    ("tyre_defl", "Tyre z_u-z_r [m]"),
    ("force", "Strut force [N]"),
)
#: Title of the road panel.
ROAD_TITLE = "Road z_r [m]"

#: The moving bodies and the trace column of each one's vertical displacement.
_MOVING = {BODY: "z_s", WHEEL: "z_u", PISTON: "z_r"}


def run_colours(run_names) -> dict[str, tuple[int, int, int]]:
    """{run: RGB 0-255} the recording logs for each run (its curves, label and strut): the
    colours of :func:`afc_mujoco.palette.colours`, the ones of every figure."""
    return _palette_colours(run_names)



#: Frame rate of the 3D rig [Hz]: the plots keep every sample, the animation
#: needs no more than the screen shows (and the file stays small).
FRAME_RATE = 50.0
#: Sample rate of the recorded plots [Hz] (at most): the viewer's curves; every
#: sample at the control rate is in timeseries.csv.
PLOT_RATE = 250.0
#: Spacing of the rigs along x [m].
SPACING = 1.3


def blueprint(run_names: list[str], signals: bool = False) -> rrb.Blueprint:
    """The default layout: the 3D rigs left (framed by the camera), the response,
    road and controller-signal panels right, each with its legend (run names in
    their colours; the viewer's legend button hides it where it covers a curve)."""
    legend = rrb.PlotLegend(corner=rrb.Corner2D.LeftTop, visible=True)
    plots = [rrb.TimeSeriesView(origin=f"/plots/{q}", name=title, plot_legend=legend) for q, title in PANELS]
    plots.append(rrb.TimeSeriesView(origin="/plots/road", name=ROAD_TITLE, plot_legend=legend))
    if signals:
        plots.append(rrb.TimeSeriesView(origin="/signals", name="Controller signals (SI)", plot_legend=legend))
    cx = 0.5 * SPACING * max(len(run_names) - 1, 0)
    span = SPACING * max(len(run_names), 1)
    eye = rrb.EyeControls3D(position=[cx, -1.5 * span - 1.5, 1.0], look_target=[cx, 0.0, 0.45],
                            eye_up=[0.0, 0.0, 1.0])
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="/rig", name="Rig", eye_controls=eye),
            rrb.Grid(*plots),
            column_shares=[2, 3],
        ),
        collapse_panels=True,
    )


def _zigzag(bottom: np.ndarray, top: np.ndarray, x: float, width: float, turns: int = 6) -> np.ndarray:
    """Strips of a coil spring [m] between heights ``bottom`` and ``top`` (n frames) at ``x``:
    shape (n, 2 turns + 2, 3), so its length follows the state frame by frame."""
    k = 2 * turns + 2
    frac = np.linspace(0.0, 1.0, k)
    side = np.zeros(k)
    side[1:-1] = np.where(np.arange(1, k - 1) % 2, width, -width)
    pts = np.zeros((len(bottom), k, 3))
    pts[:, :, 0] = x + side
    pts[:, :, 2] = bottom[:, None] + frac[None, :] * (top - bottom)[:, None]
    return pts


def _log_static_geometry(rec: rr.RecordingStream, model: mujoco.MjModel, root: str, x_offset: float,
                         floor_span: float | None = None, moving=None, y_offset: float = 0.0,
                         lanes: bool = False):
    """Boxes and cylinders of every geom, as static children of their bodies; the
    floor (a plane) only where ``floor_span`` [m] is given, wide enough for every rig
    (along x; with ``lanes`` the rigs are side by side along y, ``y_offset`` [m] apart, and the
    floor spans y).
    ``moving``: the bodies whose pose the trace sets (no static pose)."""
    moving = _MOVING if moving is None else moving
    for g in range(model.ngeom):
        gtype = model.geom_type[g]
        if gtype == mujoco.mjtGeom.mjGEOM_PLANE and floor_span is None:
            continue
        body = model.geom_bodyid[g]
        bname = model.body(body).name or "world"
        gname = model.geom(g).name or f"geom{g}"
        path = f"{root}/{bname}/{gname}"
        rgba = (np.clip(model.geom_rgba[g], 0, 1) * 255).astype(np.uint8)
        size = model.geom_size[g]
        quat = model.geom_quat[g]  # w x y z
        rec.log(path, rr.Transform3D(translation=model.geom_pos[g],
                                     quaternion=rr.Quaternion(xyzw=[quat[1], quat[2], quat[3], quat[0]])),
                static=True)
        if gtype == mujoco.mjtGeom.mjGEOM_BOX:
            rec.log(path, rr.Boxes3D(half_sizes=[size], colors=[rgba], fill_mode="solid"), static=True)
        elif gtype == mujoco.mjtGeom.mjGEOM_CYLINDER:
            rec.log(path, rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=[rgba],
                                         fill_mode="solid"), static=True)
        elif gtype == mujoco.mjtGeom.mjGEOM_PLANE and lanes:   # rigs side by side along y
            rec.log(path, rr.Transform3D(translation=model.geom_pos[g] + [0, 0.5 * floor_span, 0]), static=True)
            rec.log(path, rr.Boxes3D(half_sizes=[[size[0], max(size[1], 0.5 * floor_span + 1.2), 0.001]],
                                     colors=[rgba], fill_mode="solid"), static=True)
        elif gtype == mujoco.mjtGeom.mjGEOM_PLANE:   # one floor under every rig
            half_x = max(size[0], 0.5 * floor_span + 0.8)
            rec.log(path, rr.Transform3D(translation=model.geom_pos[g] + [0.5 * floor_span, 0, 0]), static=True)
            rec.log(path, rr.Boxes3D(half_sizes=[[half_x, max(size[1], 0.8), 0.001]], colors=[rgba],
                                     fill_mode="solid"), static=True)
    for b in range(1, model.nbody):
        name = model.body(b).name
        if name not in moving:
            rec.log(f"{root}/{name}", rr.Transform3D(translation=model.body_pos[b] + [x_offset, y_offset, 0]),
                    static=True)
    rec.log(f"{root}/world", rr.Transform3D(translation=[x_offset, y_offset, 0]), static=True)


def write_recording(path: str | Path, scenario_name: str, runs: dict, models: dict,
                    recording_id: str | None = None, speed: float | None = None) -> Path:
    """Write one .rrd with every run of a scenario.

    Args:
      path: output file (.rrd); written as ``.<name>.<random>.tmp`` beside it, then renamed.
      runs: run name -> :class:`afc_mujoco.simulation.RunResult`.
      models: run name -> compiled ``mujoco.MjModel`` of that run (geometry).
      recording_id: stable id (e.g. the scenario hash) so identical runs give
        recordings with the same id.
      speed: a half car's forward speed [m/s], for the road drawn under it
        (:mod:`afc_mujoco.recording_half_car`; half-car runs are recognised by their pitch column).
    """
    path = Path(path)
    _room_for(path.parent, sum(len(r.timeseries["t"]) for r in runs.values()))
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(8)}.tmp")
    # Claimed with O_EXCL first: the sink then writes a file of ours, never through a planted link.
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    rec = None
    ok = False
    try:
        rec = rr.RecordingStream(scenario_name, recording_id=recording_id or scenario_name,
                                 send_properties=False)
        half = any("pitch" in r.timeseries for r in runs.values())
        if half:
            from . import recording_half_car as hc
            signals = any(hc.signal_columns(r.timeseries) for r in runs.values())
            rec.save(str(tmp), default_blueprint=hc.blueprint(list(runs), signals=signals))
        else:
            signals = any(set(r.timeseries) - set(_KNOWN_COLUMNS) for r in runs.values())
            rec.save(str(tmp), default_blueprint=blueprint(list(runs), signals=signals))
        rec.send_recording_name(scenario_name)
        if half:
            _log_half_cars(rec, runs, models, speed)
        span = SPACING * (len(runs) - 1)
        palette = run_colours(runs)
        for i, (name, run) in enumerate(runs.items() if not half else ()):
            ts = run.timeseries
            model = models[name]
            root = f"/rig/{name}"
            x_off = SPACING * i
            colour = palette[name]
            _log_static_geometry(rec, model, root, x_off, floor_span=span if i == 0 else None)
            _log_rig_motion(rec, model, root, x_off, ts, colour, name, stagger=i % 2)
            ts = _decimated(ts, PLOT_RATE)
            times = rr.TimeColumn("time", duration=ts["t"])
            series = {"body_disp": ts["z_s"], "susp_defl": ts["susp_defl"], "body_acc": ts["body_acc"],
                      "tyre_defl": ts["tyre_defl"]}
            for q, values in series.items():
                ent = f"/plots/{q}/{name}"
                rec.log(ent, rr.SeriesLines(colors=[colour], names=[name]), static=True)
                rec.send_columns(ent, indexes=[times], columns=rr.Scalars.columns(scalars=values))
            for q in ("f_act", "f_cmd"):
                ent = f"/plots/force/{name}/{q}"
                c = colour if q == "f_act" else tuple(int(0.5 * v + 127) for v in colour)
                rec.log(ent, rr.SeriesLines(colors=[c], names=[f"{name} {q}"]), static=True)
                rec.send_columns(ent, indexes=[times], columns=rr.Scalars.columns(scalars=ts[q]))
            for extra in sorted(set(ts) - set(_KNOWN_COLUMNS)):
                ent = f"/signals/{name}/{extra}"
                rec.send_columns(ent, indexes=[times], columns=rr.Scalars.columns(scalars=ts[extra]))
            road = f"/plots/road/{name}"
            rec.log(road, rr.SeriesLines(colors=[colour], names=[name]), static=True)
            rec.send_columns(road, indexes=[times], columns=rr.Scalars.columns(scalars=ts["z_r"]))
        try:   # bounded: a writer thread that died on a full disk may never report back
            rec.flush(timeout_sec=_FLUSH_TIMEOUT)
        except RuntimeError as exc:    # the sink's writer thread failed (a full disk, an I/O error)
            raise _sink_error(tmp, exc) from None
        rec.disconnect()
        rec = None
        _check_written(tmp)
        os.replace(tmp, path)
        ok = True
    finally:
        if rec is not None:
            rec.disconnect()
        if not ok:
            tmp.unlink(missing_ok=True)
    return path


def _log_half_cars(rec, runs: dict, models: dict, speed: float | None) -> None:
    """Every half-car run: its car in a lane of its own, its curves."""
    from . import recording_half_car as hc
    span = hc.LANE * (len(runs) - 1)
    palette = run_colours(runs)
    for i, (name, run) in enumerate(runs.items()):
        model, root, y_off = models[name], f"/rig/{name}", hc.LANE * i
        colour = palette[name]
        moving = {model.body(b).name for b in range(1, model.nbody)}
        _log_static_geometry(rec, model, root, 0.0, floor_span=span if i == 0 else None, moving=moving,
                             y_offset=y_off, lanes=True)
        hc.log_run(rec, model, run.rig, root, y_off, run.timeseries, colour, name, FRAME_RATE, speed)
        hc.log_plots(rec, name, _decimated(run.timeseries, PLOT_RATE), colour)


#: Trace columns with a panel of their own (the rest are controller signals).
_KNOWN_COLUMNS = ("t", "z_r", "z_s", "z_u", "tyre_force", "f_act", "f_cmd", "body_disp", "susp_defl",
                  "body_acc", "tyre_defl", "wheel_acc", "road_disp", "body_disp")


def _decimated(ts: dict, rate: float) -> dict:
    """Every column of a trace at most ``rate`` [Hz] (every n-th sample)."""
    t = ts["t"]
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    step = max(1, int(round(1.0 / (rate * dt))))
    return {k: np.asarray(v)[::step] for k, v in ts.items()}


def _log_rig_motion(rec, model, root: str, x_off: float, ts: dict, colour, name: str, stagger: int = 0) -> None:
    """The moving bodies, the suspension spring and the tyre spring at :data:`FRAME_RATE`,
    and the run's label above its rig, tinted with its plot colour (every other rig's label
    ``stagger``-ed higher: side by side, long names ran into each other)."""
    t = ts["t"]
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    idx = np.arange(0, len(t), max(1, int(round(1.0 / (FRAME_RATE * dt)))))
    frames = rr.TimeColumn("time", duration=t[idx])
    z = {}
    for b, col in _MOVING.items():
        base = model.body_pos[model.body(b).id]
        tr = np.zeros((len(idx), 3))
        tr[:, 0] = base[0] + x_off
        tr[:, 1] = base[1]
        tr[:, 2] = base[2] + ts[col][idx]
        z[b] = tr[:, 2]
        rec.send_columns(f"{root}/{b}", indexes=[frames], columns=rr.Transform3D.columns(translation=tr))
    # Drawn in front of the tyre (towards the camera, past its half width): at y = 0 the tyre
    # spring lay inside the tyre's cylinder and was never seen.
    strips = {"suspension_spring": _zigzag(z[WHEEL], z[BODY], x_off - 0.12, 0.04),
              "tyre_spring": _zigzag(z[PISTON], z[WHEEL], x_off, 0.05, turns=3)}
    for pts in strips.values():
        pts[:, :, 1] = _FRONT
    light = tuple(int(0.6 * v + 100) for v in colour)
    for part, pts in strips.items():
        ent = f"{root}/{part}"
        rec.log(ent, rr.LineStrips3D.from_fields(colors=[light], radii=[0.008 if part == "tyre_spring" else 0.006]),
                static=True)
        rec.send_columns(ent, indexes=[frames],
                         columns=rr.LineStrips3D.columns(strips=pts).partition(np.ones(len(idx), int)))
    # Damper and strut: a straight rod beside the spring, from wheel to body.
    rod = np.stack([np.stack([np.full(len(idx), x_off + 0.12), np.full(len(idx), _FRONT), z[WHEEL]], 1),
                    np.stack([np.full(len(idx), x_off + 0.12), np.full(len(idx), _FRONT), z[BODY]], 1)], 1)
    rec.log(f"{root}/damper_strut", rr.LineStrips3D.from_fields(colors=[colour], radii=[0.015]), static=True)
    rec.send_columns(f"{root}/damper_strut", indexes=[frames],
                     columns=rr.LineStrips3D.columns(strips=rod).partition(np.ones(len(idx), int)))
    _log_road_ahead(rec, root, x_off, t, ts["z_r"], idx, frames, z[PISTON] - ts["z_r"][idx])
    top = float(np.max(z[BODY])) + 0.35 + 0.2 * stagger
    rec.log(f"{root}/label", rr.Points3D([[x_off, 0.0, top]], labels=[name], colors=[colour], radii=[0.02],
                                         show_labels=True), static=True)


def _log_road_ahead(rec, root: str, x_off: float, t: np.ndarray, z_r: np.ndarray, idx: np.ndarray,
                    frames, z0: np.ndarray) -> None:
    """The road the wheel meets next: z_r(t + s) for the next :data:`ROAD_AHEAD` [s],
    laid out along +x from under the wheel (where it is the piston plate's height)
    over :data:`ROAD_LENGTH` [m], just in front of the plate, one strip a frame.
    ``t`` [s], ``z_r`` [m]: the full trace; ``idx``: its frame samples; ``z0`` [m]:
    the plate's rest height at each frame."""
    ahead = np.linspace(0.0, ROAD_AHEAD, _ROAD_POINTS)
    pts = np.zeros((len(idx), _ROAD_POINTS, 3))
    pts[:, :, 0] = x_off + ahead * (ROAD_LENGTH / ROAD_AHEAD)
    pts[:, :, 1] = -0.15
    # Past the end of the run the road holds its last value (np.interp clamps).
    pts[:, :, 2] = z0[:, None] + np.interp(t[idx][:, None] + ahead[None, :], t, z_r)
    ent = f"{root}/road_ahead"
    rec.log(ent, rr.LineStrips3D.from_fields(colors=[ROAD_COLOUR], radii=[0.01]), static=True)
    rec.send_columns(ent, indexes=[frames],
                     columns=rr.LineStrips3D.columns(strips=pts.astype(np.float32)).partition(np.ones(len(idx), int)))


#: Time of road drawn ahead of each wheel [s], the length it is laid out on [m]
#: (short of the next rig), and its points (every 25 ms of road: a 20 Hz sine
#: still shows its shape).
ROAD_AHEAD = 1.0
ROAD_LENGTH = 0.7
_ROAD_POINTS = 41
#: Colour of the road drawn in 3D (RGB 0-255): amber, seen on the web viewer's white background, the
#: desktop viewer's dark one and the mid-grey floor alike (near-black was lost on the dark background,
#: grey on the floor).
ROAD_COLOUR = (235, 175, 0)
#: Where the springs and the strut are drawn [m along y]: in front of the tyre (half width 0.095 m).
_FRONT = -0.14

#: Longest wait for the recording to reach the disk [s].
_FLUSH_TIMEOUT = 300.0
#: Free space [bytes] below which the file system is taken as full after the recording.
_MIN_FREE = 64 << 10


def _room_for(folder: Path, rows: int) -> None:
    """Refuse to start on a file system without room for the recording (1 MiB plus
    256 bytes a row, over twice what a recording takes): the rerun sink, once its
    writer has failed on a full disk, may never return from ``disconnect``."""
    st = os.statvfs(folder)
    need = (1 << 20) + 256 * rows
    if st.f_bavail * st.f_frsize < need:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(folder / "recording.rrd"))


def _sink_error(tmp: Path, exc: Exception) -> OSError:
    st = os.statvfs(tmp.parent)
    if st.f_bavail * st.f_frsize < 1 << 20:
        return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp))
    return OSError(errno.EIO, f"the recording could not be written ({exc})", str(tmp))


def _check_written(tmp: Path) -> None:
    """The rerun sink reports no write error to Python: a file it could not finish
    (a full disk) is found here by fsync and by its size."""
    fd = os.open(tmp, os.O_RDONLY)
    try:
        os.fsync(fd)
        size = os.fstat(fd).st_size
    finally:
        os.close(fd)
    st = os.statvfs(tmp.parent)
    if size == 0 or st.f_bavail * st.f_frsize < _MIN_FREE:   # the sink stops silently on a full disk
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp))
