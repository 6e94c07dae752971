"""The rig's MJCF: loading, named parameter overrides, the loaded equilibrium.

Every physical value downstream is read from the *compiled* model
(:meth:`RigParams.from_model`), never typed again in Python: varying the rig is
editing ``mjcf/*.xml`` or overriding a named parameter in a scenario.

Named parameters (SI): ``sprung_mass`` [kg], ``unsprung_mass`` [kg], ``k_s``
[N/m], ``b_s`` [N s/m], ``k_t`` [N/m], ``travel_limit`` [m] (bump stops at
±travel_limit on the suspension deflection; ``None`` = off).

The spring rest lengths are derived when the model loads so that qpos = 0 is the
loaded static equilibrium: suspension ``L0 = m_s g / k_s`` (the spring carries
the body), tyre ``L0 = (m_s + m_u) g / k_t`` (the tyre carries both).  Each is
bounded by :data:`MAX_STATIC_DEFLECTION` (10 m): a mass or stiffness beyond any
car is refused naming the parameter (:class:`RigParamError`), not by MuJoCo's
compiler.
"""

from __future__ import annotations

import functools
import tomllib
from pathlib import Path
from typing import Mapping

import mujoco
import numpy as np

from .. import assets
from .contract import (BODY, PARAM_NAMES, PISTON, REQUIRED_ELEMENTS, ROAD_DRIVE, STRUT, SUSPENSION,
                       TYRE, WHEEL)

__all__ = ["RigError", "RigParamError", "MAX_STATIC_DEFLECTION", "check_static_deflection", "blamed_key",
           "param_sets", "load_param_set", "load_spec", "set_options", "build_spec", "set_equilibrium",
           "compile_rig"]

class RigError(ValueError):
    """The MJCF or a rig parameter is unusable; the message names file and key."""


class RigParamError(RigError):
    """A named rig parameter, or a quantity derived from several, is unusable; ``keys``: the named
    parameters it depends on (:func:`blamed_key` picks the one a scenario's message names)."""

    def __init__(self, message: str, keys=()):
        super().__init__(message)
        self.keys = tuple(keys)


#: Largest static deflection [m] of a suspension spring or a tyre under its load, m g / k.  A car's
#: suspension sags ~0.1-0.3 m and its tyre ~0.01-0.03 m; ten metres is no rig (and the MJCF's
#: spring rest lengths must stay finite and, for the tyre, inside its dead band, "L0 1000").
MAX_STATIC_DEFLECTION = 10.0


def check_static_deflection(what: str, load: float, k: float, formula: str, values: str, keys) -> float:
    """The static deflection load / k [m] of a spring of stiffness k [N/m] under ``load`` [N]; a
    :class:`RigParamError` naming ``formula`` with its ``values`` and ``keys`` when it is not a finite
    length of at most :data:`MAX_STATIC_DEFLECTION` in size (k <= 0: infinite)."""
    with np.errstate(all="ignore"):
        d = float(np.float64(load) / np.float64(k)) if k > 0 else float("inf")
    if not (np.isfinite(d) and abs(d) <= MAX_STATIC_DEFLECTION):
        raise RigParamError(f"the {what}'s static deflection {formula} = {d:.3g} m ({values}) is beyond any "
                            f"{what}: at most {MAX_STATIC_DEFLECTION:g} m (a car's: ~0.2 m suspension, "
                            f"~0.02 m tyre)", keys)
    return d


def blamed_key(exc: RigError, overrides: Mapping[str, float], nominal: Mapping[str, float]) -> str:
    """The scenario key to name for ``exc``: of the parameters it depends on, the overridden one
    furthest (in ratio) from its ``nominal`` value (the parameter set's), ``rig.<key>``; ``rig.mjcf``
    when none is overridden (the MJCF's own values) or the error is not about a parameter."""
    keys = [k for k in getattr(exc, "keys", ()) if k in overrides]
    if not keys:
        return "rig.mjcf"

    def distance(k):
        v, n = overrides[k], nominal.get(k)
        try:
            return abs(np.log(abs(v) / abs(n))) if v and n else float("inf")
        except (TypeError, ValueError, ZeroDivisionError):
            return float("inf")
    return f"rig.{max(keys, key=distance)}"


def param_sets() -> list[str]:
    """Names of the shipped parameter sets (mjcf/params/*.toml)."""
    return sorted(p.stem for p in (assets.mjcf_dir() / "params").glob("*.toml"))


#: Key of a parameter file whose values are those of a shipped scene file
#: (e.g. ``from_mjcf = "rig.xml"``): the values then live in the MJCF only.
FROM_MJCF = "from_mjcf"


def load_param_set(name: str) -> dict[str, float]:
    """Read a named parameter set; raises :class:`RigError` for an unknown name.

    A file with ``from_mjcf = "<scene>.xml"`` takes its masses, stiffnesses and
    damping from that shipped scene's own values (one place for them)."""
    path = assets.mjcf_dir() / "params" / f"{name}.toml"
    if not path.is_file():
        raise RigError(f"unknown parameter set {name!r}; known: {', '.join(param_sets())}")
    with path.open("rb") as f:
        values = tomllib.load(f)
    unknown = set(values) - set(PARAM_NAMES) - {FROM_MJCF}
    if unknown:
        raise RigError(f"{path}: unknown parameter(s) {sorted(unknown)}; allowed: {PARAM_NAMES}")
    if FROM_MJCF in values:
        scene = values.pop(FROM_MJCF)
        values = {**_mjcf_values(str(scene)), **values}
    return values


@functools.lru_cache(maxsize=None)
def _mjcf_values(scene: str) -> dict[str, float]:
    from .contract import RigParams
    p = RigParams.from_model(set_equilibrium(build_spec(assets.mjcf_dir() / scene)))
    return {"sprung_mass": p.sprung_mass, "unsprung_mass": p.unsprung_mass, "k_s": p.k_s, "b_s": p.b_s,
            "k_t": p.k_t}


def _check_param(key: str, value) -> None:
    if key == "travel_limit":
        if value is not None and not (np.isfinite(value) and value > 0):
            raise RigParamError(f"travel_limit must be a positive length [m] or none, got {value!r}", [key])
        return
    if not isinstance(value, (int, float)) or not np.isfinite(value):
        raise RigParamError(f"{key} must be a finite number, got {value!r}", [key])
    if key in ("sprung_mass", "unsprung_mass", "k_t") and value <= 0:
        raise RigParamError(f"{key} must be > 0, got {value!r}", [key])
    if key in ("k_s", "b_s") and value < 0:
        raise RigParamError(f"{key} must be >= 0, got {value!r}", [key])


def load_spec(path: Path, required, what: str) -> mujoco.MjSpec:
    """Parse a scene file; :class:`RigError` naming the file when it is missing, does not parse, or
    lacks one of the ``required`` (element kind, name) pairs (``what`` names the rig)."""
    problem = assets.file_refusal(path, "MJCF")
    if problem is not None:   # before MuJoCo opens it: a device or a FIFO would be read or waited on
        raise RigError(problem)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # mujoco raises ValueError with the parser's text
        raise RigError(f"{path}: cannot parse MJCF: {exc}") from None
    missing = [f"{kind} {name!r}" for kind, name in required if getattr(spec, kind)(name) is None]
    if missing:
        raise RigError(f"{path}: {what} needs {', '.join(missing)} (see mjcf/README.md)")
    return spec


def set_options(spec: mujoco.MjSpec, timestep: float | None, integrator: str | None) -> None:
    """A scenario's physics timestep [s] and integrator (None: the MJCF's), and MuJoCo's auto-reset
    off: a diverging state is never silently replaced (the physics' step check stops the run)."""
    if timestep is not None:
        spec.option.timestep = float(timestep)
    if integrator is not None:
        spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET


def build_spec(
    mjcf: str | Path | None = None,
    params: Mapping[str, float | None] | None = None,
) -> mujoco.MjSpec:
    """Parse the rig MJCF and apply named parameters (not yet the equilibrium).

    Args:
      mjcf: path of the scene file [default: the shipped mjcf/rig.xml].
      params: named parameters (see :data:`PARAM_NAMES`), SI units.
    """
    spec = load_spec(Path(mjcf) if mjcf is not None else assets.mjcf_dir() / "rig.xml", REQUIRED_ELEMENTS, "the rig")
    for key, value in (params or {}).items():
        if key not in PARAM_NAMES:
            raise RigError(f"unknown rig parameter {key!r}; allowed: {', '.join(PARAM_NAMES)}")
        _check_param(key, value)
        if key == "sprung_mass":
            spec.body(BODY).mass = float(value)
        elif key == "unsprung_mass":
            spec.body(WHEEL).mass = float(value)
        elif key == "k_s":
            spec.tendon(SUSPENSION).stiffness[0] = float(value)
        elif key == "b_s":
            spec.tendon(SUSPENSION).damping[0] = float(value)
        elif key == "k_t":
            spec.tendon(TYRE).stiffness[0] = float(value)
        elif key == "travel_limit":
            t = spec.tendon(SUSPENSION)
            if value is None:
                t.limited = mujoco.mjtLimited.mjLIMITED_FALSE
            else:
                t.limited = mujoco.mjtLimited.mjLIMITED_TRUE
                t.range = [-float(value), float(value)]
    return spec


def set_equilibrium(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """Set the spring rest lengths so that qpos = 0 is the loaded static
    equilibrium, and compile.  Masses come from a first compile (subtree masses,
    so an MJCF that adds payload bodies to the body or wheel stays right)."""
    model = spec.compile()
    g = float(-model.opt.gravity[2])
    m_s = float(model.body_subtreemass[model.body(BODY).id])
    m_u = float(model.body_subtreemass[model.body(WHEEL).id])
    k_s = float(model.tendon_stiffness[model.tendon(SUSPENSION).id])
    k_t = float(model.tendon_stiffness[model.tendon(TYRE).id])
    # The rest lengths are the static deflections: bounded first, so that an absurd mass or
    # stiffness is refused by name, not by MuJoCo's compiler ("invalid springlength in tendon").
    if k_s > 0:
        d_s = check_static_deflection("suspension", m_s * g, k_s, "m_s g / k_s",
                                      f"m_s = {m_s:.4g} kg, k_s = {k_s:.4g} N/m", ("sprung_mass", "k_s"))
        spec.tendon(SUSPENSION).springlength = [d_s, d_s]
    # k_s = 0 (a rig without a suspension spring) cannot carry the body: the
    # equilibrium is then not at zero and the run shows the body settling.
    d_t = check_static_deflection("tyre", (m_s + m_u) * g, k_t, "(m_s + m_u) g / k_t",
                                  f"m_s = {m_s:.4g} kg, m_u = {m_u:.4g} kg, k_t = {k_t:.4g} N/m",
                                  ("sprung_mass", "unsprung_mass", "k_t"))
    spec.tendon(TYRE).springlength = [d_t, 1000.0]
    return spec.compile()


def contact_free(model: mujoco.MjModel) -> bool:
    """True when the model can make no contact (contacts disabled, or no geom that collides and no
    explicit pair): its constraints are then only its limits and equalities, sized when it compiles,
    so MuJoCo's arena cannot overflow while it steps -- the one error the native physics step
    (:mod:`afc_mujoco.native.stepping`) could not pass back to Python."""
    if model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT:
        return True
    return model.npair == 0 and not bool(((model.geom_contype | model.geom_conaffinity) != 0).any())


def discard_visuals(spec: mujoco.MjSpec) -> None:
    """Drop what only a viewer uses: the geoms that neither collide nor are referenced, materials and
    textures (``MjSpec.discard_visual``, which keeps an inertia inferred from a discarded geom), the
    lights, and the cameras no sensor reads.  The dynamics are unchanged; MuJoCo no longer
    places ~16 geoms, 2 cameras and 2 lights a rig at every stage (a batched rig-step 3.1 -> 2.3 us)."""
    spec.discard_visual()
    camera = mujoco.mjtObj.mjOBJ_CAMERA
    read = {s.objname for s in spec.sensors if s.objtype == camera} | \
        {s.refname for s in spec.sensors if s.reftype == camera}
    for element in list(spec.lights) + [c for c in spec.cameras if c.name not in read]:
        spec.delete(element)


def compile_rig(
    mjcf: str | Path | None = None,
    param_set: str | None = "alleyne_hedrick",
    overrides: Mapping[str, float | None] | None = None,
    timestep: float | None = None,
    integrator: str | None = None,
    spec_hook=None,
    return_spec: bool = False,
):
    """Load the rig with a parameter set and overrides, at static equilibrium:
    the MjModel, or (model, the spec it was compiled from) with ``return_spec``.

    Args:
      mjcf: scene file [default mjcf/rig.xml].
      param_set: a name from :func:`param_sets`, or None to keep the MJCF values.
      overrides: named parameters applied after the set.
      timestep: physics timestep [s]; integrator: "RK4", "Euler", "implicit",
        "implicitfast" (default: the MJCF's).
      spec_hook: callable(spec) applied before compiling (the actuator adapter
        uses it to add the states of a dynamic actuator model).
    """
    params: dict = {}
    if param_set is not None:
        params.update(load_param_set(param_set))
    params.update(overrides or {})
    spec = build_spec(mjcf, params)
    if spec_hook is not None:
        spec_hook(spec)
    set_options(spec, timestep, integrator)
    try:
        model = set_equilibrium(spec)
    except RigParamError:
        raise
    except ValueError as exc:
        raise RigError(f"cannot compile the rig: {exc}") from None
    return (model, spec) if return_spec else model
