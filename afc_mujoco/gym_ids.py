"""The Gymnasium ids of afc-mujoco and their registration, importing neither MuJoCo nor the envs.

``afc_mujoco/QuarterCar-v0`` (:class:`afc_mujoco.gym_env.QuarterCarEnv`) and
``afc_mujoco/HalfCar-v0`` (:class:`afc_mujoco.gym_env.HalfCarEnv`).  Registered when
``afc_mujoco`` is imported with gymnasium already imported (``gym.make("afc_mujoco:afc_mujoco/QuarterCar-v0")``
imports ``afc_mujoco``), else when gymnasium is imported later; the package never imports
gymnasium itself (it costs 0.4 s and is an optional extra).  The entry points are factories
that wrap the env in ``TimeLimit`` at the scenario's control steps, so ``env.spec.max_episode_steps``
is the episode length of the scenario given (the registered spec has none: it depends on the scenario).
"""

from __future__ import annotations

__all__ = ["QUARTER_CAR", "HALF_CAR", "ENTRY_POINTS", "register_envs"]

QUARTER_CAR = "afc_mujoco/QuarterCar-v0"
HALF_CAR = "afc_mujoco/HalfCar-v0"

#: id -> entry point (``module:callable``), imported by gymnasium at ``gym.make``.
ENTRY_POINTS = {QUARTER_CAR: "afc_mujoco.gym_env:make_quarter_car",
                HALF_CAR: "afc_mujoco.gym_env:make_half_car"}


def register_envs() -> None:
    """Register the ids with gymnasium (again: nothing)."""
    import gymnasium
    for env_id, entry_point in ENTRY_POINTS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point)


class _AfterGymnasium:
    """A ``sys.meta_path`` finder that only watches: when gymnasium is imported after afc_mujoco,
    it registers the ids once gymnasium's own import has finished, then leaves ``sys.meta_path``."""

    def find_spec(self, name, path=None, target=None):
        if name != "gymnasium":
            return None
        import importlib.util
        import sys
        if self in sys.meta_path:
            sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)   # by the other finders
        loader = getattr(spec, "loader", None)
        if loader is None or not hasattr(loader, "exec_module"):
            return spec
        run = loader.exec_module

        def exec_module(module):
            run(module)
            try:
                register_envs()
            except Exception:   # registering is a convenience: never break gymnasium's import
                pass
        loader.exec_module = exec_module
        return spec


def register_on_import() -> None:
    """Register now if gymnasium is imported, else when it is."""
    import sys
    if "gymnasium" in sys.modules:
        register_envs()
    elif not any(isinstance(f, _AfterGymnasium) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterGymnasium())
