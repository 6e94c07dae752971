"""Contract: no controller option is accepted and ignored.

For every registered controller kind and every key of its parameter schema (nested
tables recursively, fixed-length tuples element by element, every alternative of a
choice), a short run with the key changed must differ from the run with the scheme's
default in some timeseries column -- or the scenario must be refused with a
:class:`ScenarioError` that names the key.

The changed value is derived from the field's type, default and bounds (halve, double,
shift; the first candidate the schema accepts).  Tables below give what cannot be
derived: a value where no automatic one exists or acts within the horizon
(``EXPLICIT``), the other keys a key only acts together with (``CONTEXT``: an ILC
setting needs ``method = "ilc"``, a monitor setting a monitor that trips), and a longer
horizon where the effect shows late (``HORIZON``).  Runs: ideal strut, 1 kHz, a 2 cm
bump inside 0.3 s, the default alleyne_hedrick rig.
"""

from __future__ import annotations

import copy
import functools
import json
import typing
from pathlib import Path

import numpy as np
import pytest
from pydantic import BaseModel, ValidationError

from afc_mujoco.controllers import CONTROLLERS
from afc_mujoco.controllers.fnafc import DEFAULT_WEIGHTS, load_network
from afc_mujoco.intelligent.fuzzy import RULE_TABLE
from afc_mujoco.scenario import ScenarioError, parse_scenario
from afc_mujoco.simulation import simulate

DURATION = 0.3   # [s]
ROAD = {"kind": "bump", "height": 0.02, "start": 0.05, "rise_time": 0.05, "plateau": 0.1, "fall_time": 0.05}

#: Parameters a kind needs to run at all (required fields).
BASE = {"schedule": {"segments": [{"until": 0.15, "controller": {"kind": "pid"}},
                                  {"controller": {"kind": "pid_afc"}}]}}

#: An ILC setting acts once the estimator learns, i.e. after an iteration.
_ILC = {"estimator.method": "ilc", "estimator.iteration": 0.1}
#: A monitor setting acts once the monitor has tripped (|Q'| above 0.01 g x m_s: at once).
_TRIPPED = {"afc.q_limit_g": 0.01}
#: A frozen accelerometer from 0.1 s (what the stuck-sample test watches for).
_FROZEN = {"faults": [{"kind": "sensor_dropout", "sensor": "body_acc", "start": 0.1, "mode": "stuck"}]}

# The tables are looked up by the key's longest matching tail ("pid.setpoint_steps"
# matches "setpoint_steps"); CONTEXT keys are relative to the table the tail is in.

#: key -> other keys set in both runs (a "faults" entry goes to the scenario).
CONTEXT = {
    "estimator.learning_rate": _ILC, "estimator.mass_min": _ILC, "estimator.mass_max": _ILC,
    "estimator.iteration": {"estimator.method": "ilc"}, "estimator.method": {"estimator.iteration": 0.1},
    "afc.monitor": _TRIPPED, "afc.fade_tau": _TRIPPED,
    "afc.stuck_samples": {"afc.q_limit_g": 1e3, "afc.error_limit": 10.0, **_FROZEN},
    "frequency_end": {"shape": "chirp"}, "duration": {"shape": "chirp"},
    "afc.position_tau": {"afc.position_gain": 1000.0},
}

#: key -> horizon [s] where the default one is too short.
HORIZON = {"estimator.iteration": 0.6}


def _scaled_weights(tmp: Path) -> str:
    net = load_network(DEFAULT_WEIGHTS)
    net.w = net.w * 1.1
    path = tmp / "weights_x1.1.json"
    net.save(path)
    return str(path)


#: key -> changed value (a callable gets a temporary folder).
EXPLICIT = {
    "setpoint_steps": [[0.1, 0.01]],
    "estimator.mass_min": 400.0,           # above the ILC start: the clip binds
    "afc.q_limit_g": 0.01,                 # the |Q'| guard trips at once
    "afc.error_limit": 1e-5,               # the drift guard trips within the run (sanafc: ~0.06 mm)
    "pid.force_limit": 0.01,               # binds on an outer PID that AFC leaves idle (< 1 N)
    "sigma_min": 1.0,                      # above the initial widths (~0.6): binds at the first update
    "rules": [list(reversed(row)) for row in RULE_TABLE],
    "network.weights": _scaled_weights,
    "network.mass_min": 300.0, "network.mass_max": 60.0,    # clips that bind on the network's output (53-78 kg)
    "nn1.mass_max": 400.0,                 # above the default floor 0.2 m_s
    "nn2.warmup": 0.1,                     # NN2 takes over within the run
    "nn2.mu0": 60.0,                       # mu adapts before its first use: 40 halves to the floor 20, as 20 does
    "mass.mass_init": 300.0,               # inside mass_range
    "controller": {"kind": "skyhook"},     # a schedule segment's controller table
}

_NO_VALUE = "<no automatic value>"


def _lookup(table: dict, key: str):
    """(prefix, entry) of the longest tail of ``key`` in ``table``, else ("", None)."""
    parts = key.split(".")
    for i in range(len(parts)):
        tail = ".".join(parts[i:])
        if tail in table:
            return "".join(p + "." for p in parts[:i]), table[tail]
    return "", None


# ---- the schema's keys -------------------------------------------------------

def _model_of(ann):
    """The pydantic model class of an annotation (Optional[Model] included), else None."""
    for a in (ann, *typing.get_args(ann)):
        if isinstance(a, type) and issubclass(a, BaseModel):
            return a
    return None


def _choices(ann):
    """The values of a Literal annotation (Optional[Literal] included), else None."""
    for a in (ann, *typing.get_args(ann)):
        if typing.get_origin(a) is typing.Literal:
            return typing.get_args(a)
    return None


def _leaves(model: type[BaseModel], value: BaseModel, prefix: str = ""):
    """(key, annotation, field info, current value) of every settable leaf."""
    for name, info in model.model_fields.items():
        key, cur, ann = prefix + name, getattr(value, name), info.annotation
        sub = _model_of(ann)
        if sub is not None and isinstance(cur, BaseModel):
            yield from _leaves(sub, cur, key + ".")
        elif typing.get_origin(ann) is list and cur and isinstance(cur[0], BaseModel):
            item = _model_of(typing.get_args(ann)[0])
            for i, entry in enumerate(cur):
                yield from _leaves(item, entry, f"{key}.{i}.")
        elif typing.get_origin(ann) is tuple and Ellipsis not in typing.get_args(ann):
            for i, (a, v) in enumerate(zip(typing.get_args(ann), cur)):
                yield f"{key}.{i}", a, info, v
        else:
            yield key, ann, info, cur


def _bounds(info):
    lo = hi = None
    for m in info.metadata:
        for attr, side in (("gt", "lo"), ("ge", "lo"), ("lt", "hi"), ("le", "hi")):
            v = getattr(m, attr, None)
            if v is not None:
                lo, hi = (v, hi) if side == "lo" else (lo, v)
    return lo, hi


def _candidates(ann, info, default) -> list:
    """Changed values to try, most natural first (each still to be validated)."""
    choices = _choices(ann)
    if choices is not None:
        return [c for c in choices if c != default]
    if isinstance(default, bool) or ann is bool:
        return [not default]
    if isinstance(default, int):
        return [default + 1, default - 1, default + 2, default - 2, 2 * default]
    if isinstance(default, float):
        lo, hi = _bounds(info)
        out = [0.5 * default, 2.0 * default, default + 1.0, default - 1.0, 0.1, 1.0]
        out += [0.5 * (b + default) for b in (lo, hi) if b is not None]
        return [v for v in out if v != default]
    if default is None and float in typing.get_args(ann):
        return [1.0, 10.0, 100.0]
    return []


def _set(params: dict, key: str, value, full: dict) -> dict:
    """A copy of the (partial) table ``params`` with the dotted ``key`` set; a missing
    sub-table is added partial, a missing list or tuple is copied from ``full``."""
    out = copy.deepcopy(params)
    node, ref = out, full
    parts = key.split(".")
    for p in parts[:-1]:
        if isinstance(node, list):
            node, ref = node[int(p)], ref[int(p)]
            continue
        if p not in node:
            node[p] = {} if isinstance(ref[p], dict) else copy.deepcopy(ref[p])
        node, ref = node[p], ref[p]
    if isinstance(node, list):
        node[int(parts[-1])] = value
    else:
        node[parts[-1]] = value
    return out


def _full(kind: str, params: dict) -> dict:
    return CONTROLLERS[kind].Params(**params).model_dump(mode="json")


def _with_context(kind: str, key: str) -> tuple[dict, list]:
    """The base table of ``kind`` with the context of ``key``, and the scenario's faults."""
    params, faults = copy.deepcopy(BASE.get(kind, {})), []
    prefix, ctx = _lookup(CONTEXT, key)
    for k, v in (ctx or {}).items():
        if k == "faults":
            faults = v
        else:
            params = _set(params, prefix + k, v, _full(kind, params))
    return params, faults


def _first_valid(kind: str, params: dict, key: str, cands: list):
    for v in cands:
        try:
            CONTROLLERS[kind].Params(**_set(params, key, v, _full(kind, params)))
        except (ValidationError, ValueError):
            continue
        return v
    return cands[0]   # none is accepted: the scenario must be refused naming the key


def _keys(kind: str):
    Params = CONTROLLERS[kind].Params
    return list(_leaves(Params, Params(**BASE.get(kind, {}))))


def _cases():
    for kind in sorted(CONTROLLERS):
        Params = CONTROLLERS[kind].Params
        for key, ann, info, _ in _keys(kind):
            tag = f"{kind}:{key}"
            explicit = _lookup(EXPLICIT, key)[1]
            if explicit is not None:
                yield pytest.param(kind, key, explicit, id=tag)
                continue
            params, _ = _with_context(kind, key)
            default = {k: v for k, _a, _i, v in _leaves(Params, Params(**params))}[key]
            cands = _candidates(ann, info, default)
            if not cands:
                yield pytest.param(kind, key, _NO_VALUE, id=tag)
            elif _choices(ann) is not None:
                for v in cands:
                    yield pytest.param(kind, key, v, id=f"{tag}={v}")
            else:
                yield pytest.param(kind, key, _first_valid(kind, params, key, cands), id=tag)


# ---- the runs ----------------------------------------------------------------

def _scenario(kind: str, params: dict, faults: list, horizon: float):
    raw = {"name": "options", "duration": horizon, "road": ROAD,
           "controllers": [{"kind": kind, **params}]}
    if faults:
        raw["faults"] = faults
    return parse_scenario(raw)


@functools.lru_cache(maxsize=None)
def _default_run(kind: str, blob: str, horizon: float) -> dict:
    spec = json.loads(blob)
    return next(iter(simulate(_scenario(kind, spec["params"], spec["faults"], horizon)).runs.values())).timeseries


def _differs(a: dict, b: dict) -> bool:
    if set(a) != set(b):
        return True
    return any(not np.array_equal(a[c], b[c], equal_nan=True) for c in a)


@pytest.mark.slow
@pytest.mark.parametrize("kind,key,value", list(_cases()))
def test_every_option_acts_or_is_refused(kind, key, value, tmp_path):
    if value == _NO_VALUE:
        pytest.fail(f"{kind}: no automatic changed value for {key}: add one to EXPLICIT")
    if callable(value):
        value = value(tmp_path)
    params, faults = _with_context(kind, key)
    horizon = _lookup(HORIZON, key)[1] or DURATION
    base = _default_run(kind, json.dumps({"params": params, "faults": faults}, sort_keys=True), horizon)
    try:
        sc = _scenario(kind, _set(params, key, value, _full(kind, params)), faults, horizon)
    except ScenarioError as exc:
        name = [p for p in key.split(".") if not p.isdigit()][-1]
        assert name in str(exc) and len(str(exc).splitlines()) == 1, f"refused without naming {key}: {exc}"
        return
    changed = next(iter(simulate(sc).runs.values())).timeseries
    assert _differs(base, changed), f"{kind}: {key} = {value!r} accepted and ignored (no column changed)"


@pytest.mark.parametrize("kind", sorted(CONTROLLERS))
def test_a_partial_table_keeps_the_schemes_defaults(kind):
    """Setting one key of a nested table to its default changes nothing: the keys left
    out keep the scheme's own defaults (not those of a generic table)."""
    Params = CONTROLLERS[kind].Params
    base = BASE.get(kind, {})
    ref, full = Params(**base), _full(kind, base)
    for key, _a, _i, default in _keys(kind):
        same = Params(**_set(base, key, json.loads(json.dumps(default)), full))
        assert same == ref, f"{kind}: setting {key} = {default!r} changed other defaults"
