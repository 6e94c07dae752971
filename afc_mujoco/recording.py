"""Headless rerun recordings of a scenario: the 3D rig and the time series.

Layout of one ``recording.rrd`` (one entity path per run, so every scheme of a
comparison sits side by side)::

    /rig/<run>/...                 3D geometry of the rig, moved by the trace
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

from .rig.contract import BODY, PISTON, WHEEL

__all__ = ["write_recording", "blueprint", "PANELS"]

#: Time-series panels of the default blueprint: (quantity, title with unit).
PANELS = (
    ("body_disp", "Sprung mass displacement z_s [m]"),
    ("susp_defl", "Suspension deflection z_s - z_u [m]"),
    ("body_acc", "Body acceleration [m/s²]"),
    ("tyre_defl", "Tyre deflection z_u - z_r [m]"),
    ("force", "Strut force f_act, command f_cmd [N]"),
)

#: The moving bodies and the trace column of each one's vertical displacement.
_MOVING = {BODY: "z_s", WHEEL: "z_u", PISTON: "z_r"}
_RUN_COLOURS = [(31, 119, 180), (214, 39, 40), (44, 160, 44), (148, 103, 189), (255, 127, 14),
                (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)]


def blueprint(run_names: list[str]) -> rrb.Blueprint:
    """The default layout: 3D rig view left, the response panels right."""
    plots = [rrb.TimeSeriesView(origin=f"/plots/{q}", name=title) for q, title in PANELS]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="/rig", name="Rig"),
            rrb.Grid(*plots),
            column_shares=[2, 3],
        ),
        collapse_panels=True,
    )


def _log_static_geometry(rec: rr.RecordingStream, model: mujoco.MjModel, root: str, x_offset: float):
    """Boxes and cylinders of every geom, as static children of their bodies."""
    for g in range(model.ngeom):
        gtype = model.geom_type[g]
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
        elif gtype == mujoco.mjtGeom.mjGEOM_PLANE:
            rec.log(path, rr.Boxes3D(half_sizes=[[size[0], size[1], 0.001]], colors=[rgba],
                                     fill_mode="solid"), static=True)
    for b in range(1, model.nbody):
        name = model.body(b).name
        if name not in _MOVING:
            rec.log(f"{root}/{name}", rr.Transform3D(translation=model.body_pos[b] + [x_offset, 0, 0]),
                    static=True)
    rec.log(f"{root}/world", rr.Transform3D(translation=[x_offset, 0, 0]), static=True)


def write_recording(path: str | Path, scenario_name: str, runs: dict, models: dict,
                    recording_id: str | None = None) -> Path:
    """Write one .rrd with every run of a scenario.

    Args:
      path: output file (.rrd); written as ``.<name>.<random>.tmp`` beside it, then renamed.
      runs: run name -> :class:`afc_mujoco.simulation.RunResult`.
      models: run name -> compiled ``mujoco.MjModel`` of that run (geometry).
      recording_id: stable id (e.g. the scenario hash) so identical runs give
        recordings with the same id.
    """
    path = Path(path)
    _room_for(path.parent, sum(len(r.timeseries["t"]) for r in runs.values()))
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(8)}.tmp")
    # Claimed with O_EXCL first: the sink then writes a file of ours, never through a planted link.
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    rec = None
    ok = False
    try:
        rec = rr.RecordingStream("afc_mujoco", recording_id=recording_id or scenario_name,
                                 send_properties=False)
        rec.save(str(tmp), default_blueprint=blueprint(list(runs)))
        for i, (name, run) in enumerate(runs.items()):
            ts = run.timeseries
            model = models[name]
            root = f"/rig/{name}"
            x_off = 1.3 * i
            _log_static_geometry(rec, model, root, x_off)
            times = rr.TimeColumn("time", duration=ts["t"])
            for b, col in _MOVING.items():
                base = model.body_pos[model.body(b).id]
                tr = np.zeros((len(ts["t"]), 3))
                tr[:, 0] = base[0] + x_off
                tr[:, 1] = base[1]
                tr[:, 2] = base[2] + ts[col]
                rec.send_columns(f"{root}/{b}", indexes=[times], columns=rr.Transform3D.columns(translation=tr))
            colour = _RUN_COLOURS[i % len(_RUN_COLOURS)]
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
            for extra in sorted(set(ts) - set(series) - {"t", "z_r", "z_s", "z_u", "tyre_force",
                                                          "f_act", "f_cmd"}):
                ent = f"/signals/{name}/{extra}"
                rec.send_columns(ent, indexes=[times], columns=rr.Scalars.columns(scalars=ts[extra]))
            road = f"/plots/road/{name}"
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
