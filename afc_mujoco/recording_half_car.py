"""The half car in a rerun recording (:func:`afc_mujoco.recording.write_recording` hands a half-car
run here).

Layout (one entity path per run, the cars side by side in lanes along y)::

    /rig/<run>/body                 the body, posed by heave z and pitch theta
    /rig/<run>/front_wheel, rear_wheel, front_road_piston, rear_road_piston
    /rig/<run>/<corner>_suspension_spring, _damper_strut, _tyre_spring
    /rig/<run>/road                 the road under the car, front axle to rear and ahead
    /plots/<quantity>/<run>         heave, pitch, front_/rear_susp_defl, front_/rear_tyre_force
    /plots/force/<run>/<corner>_f_act, <corner>_f_cmd
    /plots/road/<run>/front_z_r, rear_z_r
    /signals/<run>/<signal>         the corners' controller signals

Pose of the body: the pitch hinge's axis is -y (``mjcf/half_car.xml``), so a
pitch theta (nose up positive) is a rotation by -theta about +y, about the
centre of mass (the body frame's origin), and the body's translation is its rest
position plus the heave z [m] along +z.
"""

from __future__ import annotations

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .halfcar.contract import BODY, CORNERS, TRACE_COLUMNS, HalfCarParams, corner_name

__all__ = ["PANELS", "LANE", "blueprint", "log_run", "log_plots", "body_quaternions", "signal_columns"]

#: Time-series panels of the half car's blueprint: (quantity, title with unit).
PANELS = (   # short titles: the viewer cuts what does not fit a panel of the grid
    ("heave", "Heave z [m]"),
    ("pitch", "Pitch θ [rad]"),
    ("front_susp_defl", "Front susp. [m]"),
    ("rear_susp_defl", "Rear susp. [m]"),
    ("front_tyre_force", "Front tyre [N]"),
    ("rear_tyre_force", "Rear tyre [N]"),
    ("force", "Strut forces [N]"),
    ("road", "Road z_r [m]"),
)

#: Spacing of the cars' lanes along y [m].
LANE = 2.2
#: Road drawn under each car: from this far [m] behind the rear axle to this far ahead of the front.
ROAD_BEHIND, ROAD_AHEAD = 1.0, 2.0
_ROAD_POINTS = 61
#: Where the springs and the road are drawn beside the car, towards the camera [m along y].
_NEAR = -0.22


def signal_columns(ts: dict) -> list[str]:
    """The controller signals of a half-car trace (the columns beyond its physical ones)."""
    return sorted(set(ts) - set(TRACE_COLUMNS))


def blueprint(run_names: list[str], signals: bool = False) -> rrb.Blueprint:
    """The 3D cars left (seen from their left side and above), the panels of :data:`PANELS` right."""
    legend = rrb.PlotLegend(corner=rrb.Corner2D.LeftTop, visible=True)
    plots = [rrb.TimeSeriesView(origin=f"/plots/{q}", name=title, plot_legend=legend) for q, title in PANELS]
    if signals:
        plots.append(rrb.TimeSeriesView(origin="/signals", name="Controller signals (SI)", plot_legend=legend))
    span = LANE * max(len(run_names) - 1, 0)
    eye = rrb.EyeControls3D(position=[0.5, -4.6 - 0.7 * span, 1.5 + 0.45 * span],
                            look_target=[0.0, 0.5 * span, 0.3], eye_up=[0.0, 0.0, 1.0])
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Spatial3DView(origin="/rig", name="Half car", eye_controls=eye), rrb.Grid(*plots),
                       column_shares=[2, 3]),
        collapse_panels=True,
    )


def body_quaternions(pitch: np.ndarray) -> np.ndarray:
    """(n, 4) quaternions x, y, z, w of the body at pitch angles ``pitch`` [rad, nose up +]: a
    rotation by -pitch about +y (the hinge axis is -y)."""
    half = -0.5 * np.asarray(pitch, dtype=float)
    q = np.zeros((len(half), 4))
    q[:, 1], q[:, 3] = np.sin(half), np.cos(half)
    return q


def _strips(rec, ent: str, pts: np.ndarray, colour, radius: float, frames) -> None:
    rec.log(ent, rr.LineStrips3D.from_fields(colors=[colour], radii=[radius]), static=True)
    rec.send_columns(ent, indexes=[frames],
                     columns=rr.LineStrips3D.columns(strips=pts.astype(np.float32)).partition(np.ones(len(pts), int)))


def _translate(rec, ent: str, base, y_off: float, dz: np.ndarray, frames, quaternion=None) -> np.ndarray:
    tr = np.zeros((len(dz), 3))
    tr[:, 0], tr[:, 1], tr[:, 2] = base[0], base[1] + y_off, base[2] + dz
    cols = (rr.Transform3D.columns(translation=tr) if quaternion is None
            else rr.Transform3D.columns(translation=tr, quaternion=quaternion))
    rec.send_columns(ent, indexes=[frames], columns=cols)
    return tr


def log_run(rec, model, rig: dict, root: str, y_off: float, ts: dict, colour, name: str, frame_rate: float,
            speed: float | None) -> None:
    """One half-car run's moving 3D parts at ``frame_rate`` [Hz] (the static geometry is logged
    by the caller): body pose, wheels, pistons, each corner's spring, damper/strut and tyre spring,
    the road under the car at forward ``speed`` [m/s] (none when None), and the run's label.
    ``rig``: the run's ``HalfCarParams.as_dict()``."""
    from .recording import _zigzag
    t = ts["t"]
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    idx = np.arange(0, len(t), max(1, int(round(1.0 / (frame_rate * dt)))))
    frames = rr.TimeColumn("time", duration=t[idx])
    pos = lambda b: model.body_pos[model.body(b).id]  # noqa: E731
    body = pos(BODY)
    _translate(rec, f"{root}/{BODY}", body, y_off, ts["heave"][idx], frames, body_quaternions(ts["pitch"][idx]))
    shell = model.geom_size[model.geom("body_shell").id]
    light = tuple(int(0.6 * v + 100) for v in colour)
    for c in CORNERS:
        wheel = _translate(rec, f"{root}/{corner_name(c, 'wheel')}", pos(corner_name(c, "wheel")), y_off,
                           ts[corner_name(c, "z_u")][idx], frames)
        piston = _translate(rec, f"{root}/{corner_name(c, 'road_piston')}", pos(corner_name(c, "road_piston")),
                            y_off, ts[corner_name(c, "z_r")][idx], frames)
        x = wheel[0, 0]
        z_w = wheel[:, 2]
        z_b = body[2] - shell[2] + ts[corner_name(c, "z_s")][idx]   # the body's underside at the corner
        for part, pts, col, r in (
                ("suspension_spring", _zigzag(z_w, z_b, x - 0.1, 0.04), light, 0.006),
                ("tyre_spring", _zigzag(piston[:, 2], z_w, x, 0.05, turns=3), light, 0.006),
                ("damper_strut", _rod(x + 0.1, z_w, z_b), colour, 0.015)):
            pts[:, :, 1] = y_off + _NEAR
            _strips(rec, f"{root}/{corner_name(c, part)}", pts, col, r, frames)
    if speed is not None:
        _log_road(rec, model, HalfCarParams(**rig), root, y_off, ts, idx, frames, speed)
    # The label just ahead of the car's nose, in its own lane (above the car it sat over the next lane's).
    rec.log(f"{root}/label", rr.Points3D([[body[0] + shell[0] + 0.35, y_off, body[2]]], labels=[name],
                                         colors=[colour], radii=[0.03], show_labels=True), static=True)


def _rod(x: float, bottom: np.ndarray, top: np.ndarray) -> np.ndarray:
    pts = np.zeros((len(bottom), 2, 3))
    pts[:, :, 0] = x
    pts[:, 0, 2], pts[:, 1, 2] = bottom, top
    return pts


def _log_road(rec, model, p: HalfCarParams, root: str, y_off: float, ts: dict, idx: np.ndarray, frames,
              speed: float) -> None:
    """The road under the car: the profile along the track, as distance s [m] travelled by the
    front wheel (the front piston's trace at s = v t, the rear's, a wheelbase behind, at
    s = v t - (a + b)), drawn at the car's x: at frame time t the point at x is s = v t + x - a, so
    it meets each road piston's plate exactly at its axle."""
    t = ts["t"]
    s_front = speed * t
    s_rear = s_front - p.wheelbase
    early = s_rear < s_front[0]
    s = np.concatenate([s_rear[early], s_front])
    z = np.concatenate([ts["rear_z_r"][early], ts["front_z_r"]])
    x = np.linspace(-p.b - ROAD_BEHIND, p.a + ROAD_AHEAD, _ROAD_POINTS)
    plate = model.body_pos[model.body("front_road_piston").id, 2]
    pts = np.zeros((len(idx), _ROAD_POINTS, 3))
    pts[:, :, 0] = x
    pts[:, :, 1] = y_off + _NEAR + 0.06
    # Past the ends of the trace the road holds its first and last value (np.interp clamps).
    pts[:, :, 2] = plate + np.interp(speed * t[idx][:, None] + (x - p.a)[None, :], s, z)
    from .recording import ROAD_COLOUR   # seen on a light and a dark background
    _strips(rec, f"{root}/road", pts, ROAD_COLOUR, 0.012, frames)


def log_plots(rec, name: str, ts: dict, colour) -> None:
    """The run's curves (``ts`` already thinned) under /plots and /signals."""
    times = rr.TimeColumn("time", duration=ts["t"])

    def line(ent, values, c, label):
        rec.log(ent, rr.SeriesLines(colors=[c], names=[label]), static=True)
        rec.send_columns(ent, indexes=[times], columns=rr.Scalars.columns(scalars=values))

    pale = tuple(int(0.5 * v + 127) for v in colour)
    for q, _ in PANELS[:6]:
        line(f"/plots/{q}/{name}", ts[q], colour, name)
    for c in CORNERS:
        for q in ("f_act", "f_cmd"):
            line(f"/plots/force/{name}/{corner_name(c, q)}", ts[corner_name(c, q)], colour if q == "f_act" else pale,
                 f"{name} {c} {q}")
        line(f"/plots/road/{name}/{corner_name(c, 'z_r')}", ts[corner_name(c, "z_r")],
             colour if c == "front" else pale, f"{name} {c} road")
    for extra in signal_columns(ts):
        rec.send_columns(f"/signals/{name}/{extra}", indexes=[times], columns=rr.Scalars.columns(scalars=ts[extra]))
