"""The half car's MJCF: loading, named parameters, the loaded equilibrium.

As for the quarter car, every physical value downstream is read from the
compiled model (:func:`params_from_model`), never typed again in Python.  The
named parameters are :data:`~afc_mujoco.halfcar.contract.PARAM_NAMES` (SI).

The distances ``a`` and ``b`` are the pitch coefficients of the suspension
tendons (and of the body-height tendons the corner LVDTs read); when the rig
loads, the wheels, the road pistons and the body's corner sensor sites are
placed at x = +a and x = -b, so the geometry follows the coefficients.

The rest lengths are set so that qpos = 0 is the loaded static equilibrium: a
corner's suspension carries its static share S_f = m g b / (a + b),
S_r = m g a / (a + b), its tyre S_c + m_uc g.
"""

from __future__ import annotations

import functools
import tomllib
from pathlib import Path
from typing import Mapping

import mujoco
import numpy as np

from .. import assets
from ..rig.model import RigError, RigParamError, check_static_deflection, load_spec, set_options
from .contract import BODY, CORNERS, HEAVE, PARAM_NAMES, PITCH, HalfCarParams, corner_name

__all__ = ["param_sets", "load_param_set", "compile_half_car", "params_from_model", "REQUIRED_ELEMENTS",
           "DEFAULT_SET", "SENSORS"]

#: The parameter set a half-car scenario uses unless it names another.
DEFAULT_SET = "du_zhang"

#: Each corner's sensors (the quarter car's, prefixed).
SENSORS = ("body_acc", "wheel_acc", "susp_defl", "body_disp", "road_disp", "f_act")

_CORNER_ELEMENTS = (("body", "wheel"), ("body", "road_piston"), ("joint", "wheel_z"), ("joint", "road_z"),
                    ("tendon", "suspension"), ("tendon", "tyre"), ("tendon", "body_height"),
                    ("actuator", "strut"), ("actuator", "road_drive"), ("site", "body_imu"),
                    ("site", "wheel_imu")) + tuple(("sensor", s) for s in SENSORS)
#: (element kind, name) pairs a half-car MJCF must define.
REQUIRED_ELEMENTS = (("body", BODY), ("joint", HEAVE), ("joint", PITCH)) + tuple(
    (kind, corner_name(c, name)) for c in CORNERS for kind, name in _CORNER_ELEMENTS)


def _sets_dir() -> Path:
    return assets.mjcf_dir() / "params" / "half_car"


def param_sets() -> list[str]:
    """Names of the shipped half-car parameter sets (mjcf/params/half_car/*.toml)."""
    return sorted(p.stem for p in _sets_dir().glob("*.toml"))


def load_param_set(name: str) -> dict[str, float]:
    """A named half-car set (``from_mjcf = "<scene>.xml"`` takes the scene's own values);
    raises :class:`~afc_mujoco.rig.model.RigError` for an unknown name or key."""
    path = _sets_dir() / f"{name}.toml"
    if not path.is_file():
        raise RigError(f"unknown half-car parameter set {name!r}; known: {', '.join(param_sets())}")
    with path.open("rb") as f:
        values = tomllib.load(f)
    unknown = set(values) - set(PARAM_NAMES) - {"from_mjcf"}
    if unknown:
        raise RigError(f"{path}: unknown parameter(s) {sorted(unknown)}; allowed: {', '.join(PARAM_NAMES)}")
    if "from_mjcf" in values:
        values = {**_mjcf_values(str(values.pop("from_mjcf"))), **values}
    return values


@functools.lru_cache(maxsize=None)
def _mjcf_values(scene: str) -> dict[str, float]:
    p = params_from_model(compile_half_car(assets.mjcf_dir() / scene, None))
    return {k: getattr(p, k) for k in PARAM_NAMES}


def _check(key: str, value) -> None:
    if key not in PARAM_NAMES:
        raise RigError(f"unknown half-car parameter {key!r}; allowed: {', '.join(PARAM_NAMES)}")
    if not isinstance(value, (int, float)) or not np.isfinite(value):
        raise RigParamError(f"{key} must be a finite number, got {value!r}", [key])
    if key.endswith(("_b_s", "_k_s")):
        if value < 0:
            raise RigParamError(f"{key} must be >= 0, got {value!r}", [key])
    elif value <= 0:
        raise RigParamError(f"{key} must be > 0, got {value!r}", [key])
    elif key in _MASSES and value < mujoco.mjMINVAL:   # else MuJoCo's compiler refuses it, naming the body
        raise RigParamError(f"{key} must be at least {mujoco.mjMINVAL:g} (MuJoCo's smallest mass and inertia of a "
                            f"moving body), got {value!r}", [key])


#: The named parameters that are a body's mass [kg] or moment of inertia [kg m^2].
_MASSES = ("sprung_mass", "pitch_inertia", "front_unsprung_mass", "rear_unsprung_mass")


def _apply(spec: mujoco.MjSpec, params: Mapping[str, float]) -> None:
    for key, value in params.items():
        _check(key, value)
        v = float(value)
        if key == "sprung_mass":
            spec.body(BODY).mass = v
        elif key == "pitch_inertia":
            # Only the pitch moment (y) acts: the body's joints are a heave slide and a pitch hinge
            # through its centre of mass.  The roll and yaw moments are set equal to it so that the
            # principal moments always satisfy MuJoCo's triangle inequality (I_x + I_y >= I_z ...):
            # any positive pitch inertia compiles, none is refused for the MJCF's other two.
            spec.body(BODY).inertia = [v, v, v]
        elif key in ("a", "b"):
            continue  # tendon coefficients: set on the compiled model (_place)
        else:
            corner, what = key.split("_", 1)
            if what == "unsprung_mass":
                spec.body(corner_name(corner, "wheel")).mass = v
            elif what == "k_s":
                spec.tendon(corner_name(corner, "suspension")).stiffness[0] = v
            elif what == "b_s":
                spec.tendon(corner_name(corner, "suspension")).damping[0] = v
            elif what == "k_t":
                spec.tendon(corner_name(corner, "tyre")).stiffness[0] = v


def _pitch_wrap(model: mujoco.MjModel, tendon: str) -> int:
    """Index into ``wrap_prm`` of the pitch joint's coefficient in a fixed tendon."""
    t = model.tendon(tendon).id
    pitch = model.joint(PITCH).id
    adr, num = int(model.tendon_adr[t]), int(model.tendon_num[t])
    for j in range(adr, adr + num):
        if model.wrap_type[j] == mujoco.mjtWrap.mjWRAP_JOINT and model.wrap_objid[j] == pitch:
            return j
    raise RigError(f"tendon {tendon!r} must include the joint {PITCH!r} (its coefficient is the lever arm)")


def _lever(corner: str, a: float, b: float) -> float:
    return a if corner == "front" else -b


def _place(model: mujoco.MjModel, a: float | None, b: float | None) -> None:
    """Set the lever arms (tendon coefficients) and put wheels, pistons and sites at x = +a, -b."""
    cur_a = float(model.wrap_prm[_pitch_wrap(model, "front_suspension")])
    cur_b = -float(model.wrap_prm[_pitch_wrap(model, "rear_suspension")])
    a = cur_a if a is None else a
    b = cur_b if b is None else b
    if not (a > 0 and b > 0):
        raise RigError(f"the front pitch coefficient must be a > 0 and the rear one -b < 0 [m/rad]; got a = {a:g}, "
                       f"b = {b:g}")
    for c in CORNERS:
        x = _lever(c, a, b)
        for tendon in ("suspension", "body_height"):
            model.wrap_prm[_pitch_wrap(model, corner_name(c, tendon))] = x
        for body in ("wheel", "road_piston"):
            model.body_pos[model.body(corner_name(c, body)).id, 0] = x
        model.site_pos[model.site(corner_name(c, "body_imu")).id, 0] = x


def params_from_model(model: mujoco.MjModel) -> HalfCarParams:
    """The half car's values (SI) of a compiled model: masses from the mass matrix at qpos = 0
    (heave row: the body's subtree mass; pitch row: the inertia about the hinge), lever arms from
    the suspension tendons, springs, dampers and tyres from the tendons."""
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, d, M)
    vh, vp = model.jnt_dofadr[model.joint(HEAVE).id], model.jnt_dofadr[model.joint(PITCH).id]
    ten = lambda c, n: model.tendon(corner_name(c, n)).id  # noqa: E731
    kw = {}
    for c in CORNERS:
        kw[f"{c}_unsprung_mass"] = float(model.body_subtreemass[model.body(corner_name(c, "wheel")).id])
        kw[f"{c}_k_s"] = float(model.tendon_stiffness[ten(c, "suspension")])
        kw[f"{c}_b_s"] = float(model.tendon_damping[ten(c, "suspension")])
        kw[f"{c}_k_t"] = float(model.tendon_stiffness[ten(c, "tyre")])
    return HalfCarParams(
        sprung_mass=float(M[vh, vh]), pitch_inertia=float(M[vp, vp]),
        a=float(model.wrap_prm[_pitch_wrap(model, "front_suspension")]),
        b=-float(model.wrap_prm[_pitch_wrap(model, "rear_suspension")]),
        gravity=float(-model.opt.gravity[2]), **kw)


def _set_equilibrium(model: mujoco.MjModel) -> None:
    p = params_from_model(model)
    g = p.gravity
    for c in CORNERS:
        share = p.static_share(c)
        s, t = model.tendon(corner_name(c, "suspension")).id, model.tendon(corner_name(c, "tyre")).id
        k_s, k_t = float(model.tendon_stiffness[s]), float(model.tendon_stiffness[t])
        m_u = getattr(p, f"{c}_unsprung_mass")
        # Bounded as the quarter car's (rig.model.MAX_STATIC_DEFLECTION): the model is edited after
        # compiling, so nothing else would stop a rest length of 1e25 m (or past the tyre's dead band).
        lever = "b / (a + b)" if c == "front" else "a / (a + b)"   # the corner's share of the body
        shared = f"m = {p.sprung_mass:.4g} kg, a = {p.a:.4g} m, b = {p.b:.4g} m"
        if k_s > 0:
            model.tendon_lengthspring[s] = check_static_deflection(
                f"{c} suspension", share * g, k_s, f"m {lever} g / k_s", f"{shared}, {c}_k_s = {k_s:.4g} N/m",
                ("sprung_mass", "a", "b", f"{c}_k_s"))
        model.tendon_lengthspring[t] = [check_static_deflection(
            f"{c} tyre", (share + m_u) * g, k_t, f"(m {lever} + m_u) g / k_t",
            f"{shared}, {c}_unsprung_mass = {m_u:.4g} kg, {c}_k_t = {k_t:.4g} N/m",
            ("sprung_mass", "a", "b", f"{c}_unsprung_mass", f"{c}_k_t")), 1000.0]


def compile_half_car(mjcf: str | Path | None = None, param_set: str | None = DEFAULT_SET,
                     overrides: Mapping[str, float] | None = None, timestep: float | None = None,
                     integrator: str | None = None, spec_hooks=()) -> mujoco.MjModel:
    """The half car with a parameter set and overrides, at its loaded static equilibrium.

    Args:
      mjcf: scene file [default mjcf/half_car.xml]; param_set: a name of :func:`param_sets` or None
        (the MJCF's values); overrides: named parameters applied after the set (SI).
      timestep [s], integrator: as the quarter car's :func:`~afc_mujoco.rig.compile_rig`.
      spec_hooks: callables(spec) applied before compiling (each corner's actuator adapter).
    """
    params: dict = {}
    if param_set is not None:
        params.update(load_param_set(param_set))
    params.update(overrides or {})
    spec = load_spec(Path(mjcf) if mjcf is not None else assets.mjcf_dir() / "half_car.xml", REQUIRED_ELEMENTS,
                     "the half car")
    _apply(spec, params)
    for hook in spec_hooks:
        hook(spec)
    set_options(spec, timestep, integrator)
    try:
        model = spec.compile()
    except ValueError as exc:
        raise RigError(f"cannot compile the half car: {exc}") from None
    _place(model, params.get("a"), params.get("b"))
    _set_equilibrium(model)
    return model
