"""Controllers from the user's own code, and the scenario models of every controller kind.

A controller class registered with ``@register`` (see
:mod:`afc_mujoco.controllers.base`) becomes a ``kind`` of the scenario by
either of two routes:

* an installed package names its module in the entry-point group
  ``afc_mujoco.controllers`` (``[project.entry-points."afc_mujoco.controllers"]
  my_sky = "mypkg.mymod"``); the group is loaded at the first scenario read;
* a scenario lists modules in its top-level ``plugins`` key: an importable
  module name (``"mypkg.mymod"``) or a ``.py`` file, relative to the scenario
  file (``"my_controller.py"``).  They are imported before validation.

The controller models (one pydantic model per kind, discriminated by ``kind``)
are rebuilt whenever the registry has grown, so validation, error messages and
``afc-mujoco schema`` know the new kinds.  A user kind's model pickles by its
kind and origin, so a worker process imports the same module before it reads
the scenario.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import importlib.util
import sys
from pathlib import Path
from typing import Annotated, Literal, Optional, Union

from pydantic import Field, create_model

from .controllers import CONTROLLERS
from .messages import one_line

__all__ = ["ENTRY_POINT_GROUP", "CONTROLLER_MODELS", "controller_union", "load_entry_points",
           "import_plugins", "sync", "prepare", "PluginError"]

#: The entry-point group of installed controller modules.
ENTRY_POINT_GROUP = "afc_mujoco.controllers"

#: kind -> the pydantic model of a ``[[controllers]]`` table of that kind.
CONTROLLER_MODELS: dict = {}

#: kind -> where a user controller came from (module name or .py file), for workers.
ORIGINS: dict[str, str] = {}

_entry_points_loaded = False


class PluginError(ValueError):
    """A plugin module that cannot be found or imported (the message names it)."""


def _name_field():
    # Imported late: scenario.py imports this module.
    from .scenario import MAX_NAME, NAME_PATTERN
    return (Optional[str], Field(None, pattern=NAME_PATTERN, max_length=MAX_NAME,
                                 description="run name (default: the kind)"))


def _new_user_model(kind: str, origin: str):
    """The controller model of ``kind`` in a fresh process (unpickling)."""
    if kind not in CONTROLLERS:
        load_entry_points()
    if kind not in CONTROLLERS:
        _import_one(origin, None)
    sync()
    model = CONTROLLER_MODELS[kind]
    return model.__new__(model)


class _ByKind:
    """Pickles a user kind's model by kind and origin (its class lives in no module)."""

    def __reduce__(self):
        origin = ORIGINS.get(self.kind, CONTROLLERS[self.kind].__module__)
        return _new_user_model, (self.kind, origin), self.__getstate__()


def _controller_model(kind: str, cls):
    user = kind in ORIGINS or not cls.__module__.startswith("afc_mujoco.")
    bases = (cls.Params, _ByKind) if user else cls.Params
    return create_model(f"Controller_{kind}", __base__=bases, __doc__=(cls.__doc__ or "").strip(),
                        __module__="afc_mujoco.scenario",
                        kind=(Literal[kind], ...), name=_name_field())


def controller_union():
    """The discriminated union of every registered kind's model."""
    return Annotated[Union[tuple(CONTROLLER_MODELS.values())], Field(discriminator="kind")]


def _note_origins(before: set, origin: str) -> None:
    for k in CONTROLLERS.keys() - before:
        ORIGINS[k] = origin


def load_entry_points() -> None:
    """Import the modules of the ``afc_mujoco.controllers`` entry points (once)."""
    global _entry_points_loaded
    if _entry_points_loaded:
        return
    _entry_points_loaded = True
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        before = set(CONTROLLERS)
        try:
            obj = ep.load()
        except _IMPORT_ERRORS as exc:
            raise PluginError(f"entry point {ep.name} = {ep.value!r} ({ENTRY_POINT_GROUP}): "
                              f"{_import_failure(exc)}") from None
        if isinstance(obj, type) and getattr(obj, "kind", "") and obj.kind not in CONTROLLERS:
            from .controllers import register   # an entry point may name the class itself
            register(obj)
        _note_origins(before, ep.value.split(":")[0])


#: What importing a plugin may raise and still be a one-line error: a module that calls ``sys.exit``
#: on import is refused, never a silent exit of the whole command (KeyboardInterrupt goes through).
_IMPORT_ERRORS = (Exception, SystemExit)


def _import_failure(exc: BaseException) -> str:
    """What went wrong importing a plugin, in one line."""
    if isinstance(exc, SystemExit):
        return f"the module called sys.exit({exc.code!r}) on import"
    msg = one_line(exc)
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__


def _import_one(spec: str, base_dir: Path | None) -> None:
    before = set(CONTROLLERS)
    if spec.endswith(".py"):
        path = Path(spec)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        path = path.resolve()
        if not path.is_file():
            raise PluginError(f"plugin file not found: {path}")
        name = f"afc_mujoco_plugin_{path.stem}_{hashlib.sha256(str(path).encode()).hexdigest()[:12]}"
        if name not in sys.modules:
            module_spec = importlib.util.spec_from_file_location(name, path)
            module = importlib.util.module_from_spec(module_spec)
            sys.modules[name] = module
            try:
                module_spec.loader.exec_module(module)
            except _IMPORT_ERRORS as exc:
                del sys.modules[name]
                raise PluginError(f"plugin {spec}: {_import_failure(exc)}") from None
        origin = str(path)
    else:
        try:
            importlib.import_module(spec)
        except _IMPORT_ERRORS as exc:
            sys.modules.pop(spec, None)  # a module that exited half-imported is no module
            raise PluginError(f"plugin {spec!r}: {_import_failure(exc)}") from None
        origin = spec
    _note_origins(before, origin)


def import_plugins(specs, base_dir: Path | None = None) -> None:
    """Import a scenario's ``plugins`` (module names or ``.py`` files relative to ``base_dir``)."""
    for spec in specs:
        _import_one(str(spec), base_dir)


def sync() -> bool:
    """Load the entry points, then rebuild the controller models and the Scenario
    model if the registry has grown; True if anything was rebuilt."""
    load_entry_points()
    new = [k for k in CONTROLLERS if k not in CONTROLLER_MODELS]
    if not new:
        return False
    for k in new:
        CONTROLLER_MODELS[k] = _controller_model(k, CONTROLLERS[k])
    from . import scenario
    for k in new:
        setattr(scenario, CONTROLLER_MODELS[k].__name__, CONTROLLER_MODELS[k])
    # Scenario.controllers takes the grown union; pydantic rebuilds its validator and schema.
    scenario.Scenario.model_fields["controllers"].annotation = list[controller_union()]
    scenario.Scenario.model_rebuild(force=True)
    return True


def prepare(raw, base_dir: Path | None) -> None:
    """Before a scenario (``raw``, as read from TOML) is validated: import its
    ``plugins`` and bring the models up to date.  Raises :class:`PluginError`."""
    specs = raw.get("plugins") if isinstance(raw, dict) else None
    if isinstance(specs, list):
        import_plugins([s for s in specs if isinstance(s, str)], base_dir)
    sync()
