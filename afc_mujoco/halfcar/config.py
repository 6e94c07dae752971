"""Validation of a half-car scenario (``[rig] kind = "half_car"``), one line per problem.

What the half car runs: every controller kind (each corner its own instance,
``lqr`` one whole-body design), every actuator kind with its force loop, every
road kind (the rear road delayed by wheelbase / speed).  What it refuses, so
that no accepted option is silently ignored: sensor and converter models
(``[sensors]``, ``[daq]``), faults, and a physics-rate trace -- the half car
observes exact readings at the control rate.
"""

from __future__ import annotations

import math

__all__ = ["half_car_errors", "SPEED_RTOL"]

#: Relative tolerance [-] within which ``rig.speed`` and ``road.speed`` agree: far above rounding
#: (a speed written twice, or computed, differs in its last digits, ~1e-16) and far below any change
#: of speed a study means; rig.speed is the one used.
SPEED_RTOL = 1e-9


def half_car_errors(sc, mjcf) -> list[str]:
    """Problems of a parsed half-car scenario (its MJCF at ``mjcf``); designs its controllers once."""
    from ..rig.model import RigError
    from ..sensors import needs_model
    from . import model as _model
    from .simulate import corner_adapters, design_controllers, half_car_model, nominal_half_car
    errors = []
    if needs_model(sc.sensors, sc.daq):
        errors.append("sensors/daq: the half car observes exact readings; sensor and converter models are "
                      "quarter-car only")
    if sc.faults:
        errors.append("faults: faults are quarter-car only; remove [[faults]] from the half-car scenario")
    if sc.output.trace == "physics":
        errors.append('output.trace: the half car records at the control rate; use trace = "control"')
    road_speed = getattr(sc.road, "speed", None)
    given = "speed" in sc.road.model_fields_set and road_speed is not None
    if given and not (isinstance(road_speed, (int, float)) and math.isfinite(road_speed) and road_speed > 0):
        # the sign first: rig.speed replaces the road's, so the road never checks its own
        errors.append(f"road.speed: must be a finite speed > 0 [m/s], got {road_speed!r}")
    elif sc.rig.speed is not None and given and not math.isclose(road_speed, sc.rig.speed, rel_tol=SPEED_RTOL):
        errors.append(f"road.speed: {road_speed:.12g} m/s and rig.speed {sc.rig.speed:.12g} m/s must agree (to a "
                      f"relative {SPEED_RTOL:g}; give one of them)")
    else:
        try:
            sc.rig.forward_speed(sc.road)
        except ValueError as exc:
            errors.append(str(exc))
    if sc.rig.param_set != "mjcf" and sc.rig.param_set not in _model.param_sets():
        errors.append(f"rig.param_set: unknown half-car parameter set {sc.rig.param_set!r}; known: "
                      f"{', '.join(_model.param_sets())}, or \"mjcf\"")
        return errors
    if not mjcf.is_file():
        return errors
    try:
        nominal_half_car(sc)
        half_car_model(sc, corner_adapters(sc, False), ("none",))  # the passive run reuses it
    except RigError as exc:   # a parameter's problem names the parameter (rig.mjcf: the file's)
        from ..scenario import rig_blame
        errors.append(f"{rig_blame(exc, sc.rig.overrides(), sc.rig.set_name(), _model.load_param_set)}: {exc}")
        return errors
    if errors:
        return errors
    return design_controllers(sc)
