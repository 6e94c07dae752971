"""Gymnasium environments of a scenario's run: ``afc_mujoco/QuarterCar-v0``, ``afc_mujoco/HalfCar-v0``.

Needs the optional extra ``gym`` (``pip install 'afc-mujoco[gym]'``).  Importing ``afc_mujoco``
registers both ids (:mod:`afc_mujoco.gym_ids`)::

    import gymnasium as gym
    env = gym.make("afc_mujoco:afc_mujoco/QuarterCar-v0", scenario="lqr_hinf_iso8608", run="lqr",
                   random_road=True)
    obs, info = env.reset(seed=1)          # a road realisation of seed 1

``gym.make`` wraps the env in ``TimeLimit`` at the scenario's control steps (the env itself
truncates there too), so ``env.spec.max_episode_steps`` is the episode length of the scenario
given; ``gym.make(..., max_episode_steps=n)`` shortens it.

Quarter car (:class:`QuarterCarEnv`).  Action: the normalised desired strut force in [-1, 1]
(float32, shape (1,)), scaled by :attr:`QuarterCarEnv.force_bound` [N].  Observation: the float64
vector of :data:`~afc_mujoco.rig.contract.SENSORS` in that order (body_acc, wheel_acc [m/s^2],
susp_defl, body_disp, road_disp [m], f_act [N]); the time ``t`` [s] is in ``info["t"]``.  The
observation space is bounded by the rig (:func:`observation_bounds`): L = ``sim.divergence_limit``
[m] (a run whose body or wheel moves L from the road has diverged) and Z = 0.5 m (the largest road
displacement of the rig's piston) bound road_disp by Z, body_disp by Z + L and susp_defl by 2 L;
the accelerations by the spring and tyre forces at L plus the strut's largest force, on the wheel
mass, (k_s 2L + k_t L + F) / m_u; f_act by the strut's largest force F (the action bound, or the
actuator's ``force_scale`` A P_s if larger); each widened by the channel's sensor bias, drift over
the run, six noise standard deviations and resolution, and cut to its A/D range where it has one.
A reading beyond (a run about to diverge, a noise sample beyond six sigma) is clipped to them.

The reward is that of :class:`~afc_mujoco.env.RewardWeights` (``comfort``, ``travel``,
``road_holding`` keywords).  ``terminated`` on a diverged step or a bump-stop contact (then the
reward is ``divergence_penalty`` for a divergence), ``truncated`` at the scenario's duration.

Seeds: ``reset(seed=s)`` seeds :attr:`np_random`; with ``random_road=True`` (a road kind with a
seed: ``iso8608``) every reset draws a new realisation of the scenario's road, its phases (and
the sensor noise) seeded from ``np_random``: the same seed gives the same episode, another seed
another road.  Without it the road is the scenario's, the same every episode.

Rendering: ``render_mode="rgb_array"`` renders the rig with MuJoCo's offscreen renderer
(``mujoco.Renderer``, :attr:`QuarterCarEnv.render_size`); it needs OpenGL: on a headless machine
set ``MUJOCO_GL=egl`` (or ``osmesa``) before importing afc_mujoco (without a display the package
sets ``MUJOCO_GL=disable``, and then rendering refuses in one line).

Half car (:class:`HalfCarEnv`, a half-car scenario: ``rig.kind = "half_car"``): the same with two
struts (action shape (2,): front, rear), observation the front then the rear corner's readings
(shape (12,)), reward from the heave acceleration and both corners' deflections and tyre loads.

Strict: ``step`` before the first ``reset`` or after ``terminated``/``truncated`` raises
``gymnasium.error.ResetNeeded`` ("call reset() before step()"); an action that is not a
finite real array of the action's shape -- another shape, a string, a bool, a complex, a NaN or an
infinity -- raises a ValueError naming the action space (a value outside [-1, 1] is clipped).
``render_mode`` other than None / ``"rgb_array"`` and ``random_road=True`` on a deterministic
road raise a ValueError naming the argument.
"""

from __future__ import annotations

import math
import os
from dataclasses import fields

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
except ImportError:  # pragma: no cover - the message is the point
    raise ImportError("afc_mujoco.gym_env needs gymnasium: pip install 'afc-mujoco[gym]'") from None

from . import gym_ids
from .env import DEFAULT_FORCE_BOUND_LOADS, RewardWeights, action_value, make_env, resolve_scenario
from .rig.contract import SENSORS

__all__ = ["QuarterCarEnv", "HalfCarEnv", "ENV_ID", "HALF_CAR_ENV_ID", "make_quarter_car", "make_half_car",
           "observation_bounds"]

ENV_ID = gym_ids.QUARTER_CAR
HALF_CAR_ENV_ID = gym_ids.HALF_CAR

#: ``RigEnvironment.ended_by`` -> how the episode ended (the ResetNeeded message).
_ENDED = {"time": "the episode was truncated at the scenario's duration",
          "bump_stop": "the episode terminated on a bump-stop contact",
          "diverged": "the episode terminated: the simulation diverged"}

#: MUJOCO_GL values with which MuJoCo has no OpenGL.
_NO_GL = ("disable", "disabled", "off", "false", "0")

#: Largest road displacement of the rig's piston [m] (afc_mujoco.scenario.MAX_ROAD_DISPLACEMENT).
_ROAD_MAX = 0.5


#: Validated scenarios by (file, overrides, file's mtime and size): validation designs every run's
#: controller (an H-infinity synthesis takes a second), so a second gym.make of a scenario reuses
#: it.  A Scenario is safe to share: each environment compiles a private copy of the rig and
#: builds its own controller, road and sensor models.
_SCENARIOS: dict = {}


def _scenario(scenario, overrides):
    from pathlib import Path

    from . import assets
    from .scenario import Scenario
    if isinstance(scenario, Scenario):
        return resolve_scenario(scenario, overrides)
    try:
        path = Path(assets.resolve_named(Path(scenario), "", "examples", "seed"))
        st = path.stat()
        key = (str(path.resolve()), tuple(overrides or ()), st.st_mtime_ns, st.st_size)
    except (OSError, TypeError, ValueError):
        return resolve_scenario(scenario, overrides)   # its own error
    if key not in _SCENARIOS:
        if len(_SCENARIOS) >= 8:
            _SCENARIOS.pop(next(iter(_SCENARIOS)))
        _SCENARIOS[key] = resolve_scenario(scenario, overrides)
    return _SCENARIOS[key]


def _check_render_mode(cls: str, render_mode) -> None:
    if render_mode not in (None, "rgb_array"):
        raise ValueError(f"{cls}: render_mode must be None or 'rgb_array', got {render_mode!r}")


def _random_road_kind(sc) -> bool:
    from .roads import ROAD_KINDS
    cls = ROAD_KINDS.get(sc.road.kind)
    return cls is not None and any(f.name == "seed" for f in fields(cls) if f.init)


def _check_random_road(cls: str, sc, random_road) -> bool:
    if not isinstance(random_road, bool):
        raise ValueError(f"{cls}: random_road must be True or False, got {random_road!r}")
    if random_road and not _random_road_kind(sc):
        raise ValueError(f"{cls}: random_road=True needs a random road (a kind with a seed: iso8608); the road of "
                         f"scenario {sc.name!r} is {sc.road.kind!r}, the same every episode")
    return random_road


def _episode_road(sc, seed: int):
    """The scenario's road with its random phases seeded by ``seed``."""
    from .roads import make_road
    from .scenario import _road_params
    params = _road_params(sc, sc.base_dir)
    params["seed"] = int(seed)
    return make_road(sc.road.kind, params)


class _Renderer:
    """MuJoCo's offscreen renderer of a physics, a free camera looking at the rig."""

    def __init__(self, cls: str, physics, width: int = 480, height: int = 480):
        gl = os.environ.get("MUJOCO_GL", "").lower().strip()
        if gl in _NO_GL:
            raise RuntimeError(f"{cls}: render_mode='rgb_array' needs OpenGL, and MUJOCO_GL={gl}: set MUJOCO_GL=egl "
                               "(headless) or glfw (a display) before importing afc_mujoco")
        import mujoco
        model = physics.model.ptr
        width = min(width, int(model.vis.global_.offwidth))
        height = min(height, int(model.vis.global_.offheight))
        try:
            self._renderer = mujoco.Renderer(model, height=height, width=width)
        except Exception as exc:   # no EGL/OSMesa library, no device: MuJoCo's own errors
            raise RuntimeError(f"{cls}: render_mode='rgb_array': no OpenGL context with MUJOCO_GL={gl or 'glfw'} "
                               f"({type(exc).__name__}: {' '.join(str(exc).split())[:200]}); on a headless "
                               "machine set MUJOCO_GL=egl") from None
        self._camera = mujoco.MjvCamera()
        mujoco.mjv_defaultFreeCamera(model, self._camera)
        self._camera.azimuth, self._camera.elevation = 90.0, -10.0
        self._physics = physics
        self.size = (height, width)

    def render(self) -> np.ndarray:
        self._renderer.update_scene(self._physics.data.ptr, camera=self._camera)
        return self._renderer.render()

    def close(self):
        self._renderer.close()


def _channel_margin(sc, name: str) -> tuple[float, float | None]:
    """(margin [unit], A/D range or None) of a sensor channel: bias, drift over the run, six noise
    standard deviations and the resolution."""
    c = getattr(sc.sensors, name, None)
    if c is None:
        return 0.0, None
    std = math.hypot(c.noise_std, c.noise_density * math.sqrt(0.5 / sc.sim.control_timestep))
    return abs(c.bias) + abs(c.drift) * sc.duration + 6.0 * std + c.resolution, c.adc_range


def observation_bounds(sc, rig, force: float) -> np.ndarray:
    """Upper bounds of |reading| of :data:`~afc_mujoco.rig.contract.SENSORS` (see the module text).

    sc: the scenario; rig: a quarter car's :class:`~afc_mujoco.rig.contract.RigParams` (a half car's
    corner); force: the strut's largest force [N] (0: no strut)."""
    lim = sc.sim.divergence_limit
    force = max(force, 1.0)
    acc = (rig.k_s * 2 * lim + rig.k_t * lim + force) / rig.unsprung_mass
    physical = {"body_acc": acc, "wheel_acc": acc, "susp_defl": 2 * lim, "body_disp": _ROAD_MAX + lim,
                "road_disp": _ROAD_MAX, "f_act": force}
    out = []
    for name in SENSORS:
        margin, adc = _channel_margin(sc, name)
        high = physical[name] + margin
        out.append(min(high, adc) if adc else high)
    return np.array(out, dtype=np.float64)


def _strut_force(adapter, bound: float) -> float:
    scale = getattr(getattr(adapter, "model", None), "force_scale", None)
    return max(bound, float(scale) if scale and math.isfinite(scale) else 0.0)


class _RigGymEnv(gymnasium.Env):
    """What both environments share: the strict step, the clipping, the seeds, rendering."""

    # render_fps: a video's rate (a frame per control step would be 1 kHz)
    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}
    _n_actions = 1

    def _setup(self, sc, render_mode, random_road, n_steps: int):
        self._random_road = _check_random_road(type(self).__name__, sc, random_road)
        self.render_mode = render_mode
        #: Control steps of an episode (the TimeLimit of gym.make).
        self.n_steps = int(n_steps)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self._n_actions,), dtype=np.float32)
        self._renderer = None
        #: Why step() needs a reset() first (None during an episode); the dm_control environment
        #: would silently start a new episode instead (dm_env's convention), with no reward.
        self._ended: str | None = "no episode has started"

    def _space(self, high: np.ndarray):
        self._high = np.asarray(high, dtype=np.float64)
        self.observation_space = spaces.Box(-self._high, self._high, dtype=np.float64)
        self._last = np.zeros(len(self._high))

    def _clip(self, v: np.ndarray) -> np.ndarray:
        return np.clip(np.nan_to_num(v, nan=0.0), -self._high, self._high)

    def _episode_seed(self) -> int:
        return int(self.np_random.integers(2 ** 31 - 1))

    def _action(self, action) -> np.ndarray:
        if self._ended is not None:
            raise gymnasium.error.ResetNeeded(f"{type(self).__name__}.step: {self._ended}; call reset() before step()")
        shape = (self._n_actions,)
        if self._n_actions == 1:
            a = action_value(action, f"{type(self).__name__}.step", shapes=(shape,), finite=True,
                             expected=self._expected_action)
            return np.array([min(1.0, max(-1.0, a))])
        try:
            arr = np.asarray(action) if not isinstance(action, (str, bytes)) else None
        except (ValueError, TypeError):   # a ragged sequence
            arr = None
        if arr is None or arr.dtype.kind not in "iuf" or arr.shape != shape or not np.all(np.isfinite(arr)):
            got = (f"a {type(action).__name__}" if arr is None or arr.dtype.kind not in "iuf"
                   else f"shape {arr.shape}" if arr.shape != shape else f"{arr.tolist()!r}")
            raise ValueError(f"{type(self).__name__}.step: action must be {self._expected_action()}, got {got}")
        return np.clip(arr.astype(float), -1.0, 1.0)

    def _expected_action(self) -> str:   # built only for the error message
        return f"a finite real array of shape ({self._n_actions},) in the action space {self.action_space}"

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class QuarterCarEnv(_RigGymEnv):
    """One run of a quarter-car scenario as a Gymnasium environment (see the module text).

    scenario: a Scenario, a scenario file or a shipped name; run: index or
    name (None: the first run with a strut); overrides: ``key=value``
    settings; comfort, travel, road_holding: reward weights [-];
    force_bound: force at action 1 [N] (default: see :mod:`afc_mujoco.env`);
    divergence_penalty: reward of a diverged step [-]; random_road: a new road
    realisation every reset (a random road kind); render_mode: None or ``"rgb_array"``.
    """

    def __init__(self, scenario="lqr_hinf_iso8608", run=None, overrides=None, *, comfort: float = 1.0,
                 travel: float = 0.1, road_holding: float = 0.1, force_bound: float | None = None,
                 divergence_penalty: float = -1e3, render_mode=None, random_road: bool = False):
        _check_render_mode("QuarterCarEnv", render_mode)
        sc = _scenario(scenario, overrides)
        self._env = make_env(sc, run, action="force", force_bound=force_bound,
                             reward=RewardWeights(comfort, travel, road_holding), terminate_on_bump_stop=True)
        self._setup(sc, render_mode, random_road, self._env.n_steps)
        spec = self._env.action_spec()
        #: Force [N] of action 1 (0 for a passive run: the action is ignored).
        self.force_bound = float(np.max(spec.maximum))
        self._penalty = float(divergence_penalty)
        rig = self._env.physics.rig
        self._space(observation_bounds(sc, rig, _strut_force(self._env.adapter, self.force_bound)))
        if render_mode == "rgb_array":
            self._renderer = _Renderer("QuarterCarEnv", self._env.physics)
            #: (height, width) of a rendered frame [px].
            self.render_size = self._renderer.size

    @property
    def rig_env(self):
        """The underlying :class:`~afc_mujoco.env.RigEnvironment`."""
        return self._env

    def _vector(self, obs) -> np.ndarray:
        return self._clip(np.array([obs[k] for k in SENSORS], dtype=np.float64))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if self._random_road:
            s = self._episode_seed()
            self._env.set_road(_episode_road(self._env.scenario, s), seed=s)
        ts = self._env.reset()
        self._ended = None
        self._last = self._vector(ts.observation)
        return self._last.copy(), {"run": self._env.run_name, "t": float(ts.observation["t"])}

    def step(self, action):
        a = float(self._action(action)[0])
        ts = self._env.step(a * self.force_bound)      # a float: checked here, not again
        ended = self._env.ended_by
        info = {"t": float(ts.observation["t"])}
        if ended:
            info["ended_by"] = ended
            self._ended = _ENDED[ended]
        if ended == "diverged":  # the state is unusable: keep the last good observation
            return self._last.copy(), self._penalty, True, False, info
        obs = self._vector(ts.observation)
        self._last = obs
        reward = float(ts.reward) if math.isfinite(ts.reward) else self._penalty
        return obs.copy(), reward, ended == "bump_stop", ended == "time", info

    def close(self):
        super().close()
        self._env.close()


class HalfCarEnv(_RigGymEnv):
    """One run of a half-car scenario as a Gymnasium environment (see the module text).

    scenario, run, overrides, random_road, render_mode, divergence_penalty: as
    :class:`QuarterCarEnv`'s (default scenario: the shipped ``half_car/iso8608_class_c``);
    comfort, travel, road_holding: weights [-] of the reward
    ``-(comfort (a_heave/g)^2 + travel mean_c (d_c/0.1 m)^2 + road_holding mean_c (ΔF_c/F_c)^2)``
    per control step (ground truth: the heave acceleration, each corner's suspension deflection
    and dynamic tyre load over its static load); force_bound: each strut's force at action 1 [N]
    (default: :data:`~afc_mujoco.env.DEFAULT_FORCE_BOUND_LOADS` times the larger corner's static
    tyre load).
    """

    _n_actions = 2

    def __init__(self, scenario="half_car/iso8608_class_c", run=None, overrides=None, *, comfort: float = 1.0, travel: float = 0.1,
                 road_holding: float = 0.1, force_bound: float | None = None, divergence_penalty: float = -1e3,
                 render_mode=None, random_road: bool = False):
        _check_render_mode("HalfCarEnv", render_mode)
        from . import actuation
        from .env import resolve_run
        from .halfcar.contract import CORNERS
        from .halfcar.physics import HalfCarPhysics
        from .halfcar.simulate import run_model
        sc = _scenario(scenario, overrides)
        if not sc.rig.half_car:
            raise ValueError(f"HalfCarEnv: scenario {sc.name!r} is a quarter car (rig.kind); use "
                             f"{ENV_ID} (QuarterCarEnv)")
        self._weights = RewardWeights(comfort, travel, road_holding)
        self._sc = sc
        cfg = sc.controllers[resolve_run(sc, run)]
        self.run_name = cfg.name or cfg.kind
        model, self._adapters = run_model(sc, cfg)
        self._physics = HalfCarPhysics.from_mj_model(model)
        self._physics.divergence_limit = sc.sim.divergence_limit
        rig = self._physics.rig
        self._rig, self._corners = rig, CORNERS
        self._setup(sc, render_mode, random_road, sc.n_control_steps)
        self._loops = None
        strut = not isinstance(self._adapters[0], actuation.NoStrut)
        if isinstance(self._adapters[0], actuation.ModelStrut):
            from .controllers.force_loop import ForceLoop
            self._loops = [ForceLoop(sc.force_loop, a.model, sc.sim.control_timestep, design=a.design)
                           for a in self._adapters]
        if not strut:
            self.force_bound = 0.0
        elif force_bound is not None:
            if not (force_bound > 0 and math.isfinite(force_bound)):
                raise ValueError(f"HalfCarEnv: force_bound must be a finite force > 0 [N], got {force_bound!r}")
            self.force_bound = float(force_bound)
        else:
            self.force_bound = DEFAULT_FORCE_BOUND_LOADS * max(rig.static_tyre_load(c) for c in CORNERS)
        self._penalty = float(divergence_penalty)
        force = _strut_force(self._adapters[0], self.force_bound) if strut else 0.0
        self._space(np.concatenate([observation_bounds(sc, rig.corner(c), force) for c in CORNERS]))
        self._static = np.array([rig.static_tyre_load(c) for c in CORNERS])
        self._task = self._make_task(None)
        if render_mode == "rgb_array":
            self._renderer = _Renderer("HalfCarEnv", self._physics)
            self.render_size = self._renderer.size

    def _make_task(self, road):
        from dm_control.rl import control

        from .halfcar.simulate import wheelbase_delay
        from .halfcar.task import HalfCarTask
        from .scenario import make_scenario_road
        sc = self._sc
        task = HalfCarTask(road if road is not None else make_scenario_road(sc), wheelbase_delay(sc, self._rig),
                           sc.n_control_steps, sc.sim.timestep, sc.sim.n_sub_steps, self._adapters)
        self._env = control.Environment(self._physics, task, time_limit=float("inf"),
                                        n_sub_steps=sc.sim.n_sub_steps)
        return task

    def _vector(self, obs) -> np.ndarray:
        return self._clip(np.array([obs[c][k] for c in self._corners for k in SENSORS], dtype=np.float64))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if self._random_road:
            self._task = self._make_task(_episode_road(self._sc, self._episode_seed()))
        if self._loops is not None:
            for loop in self._loops:
                loop.reset()
        with self._task.callbacks(self._physics):
            ts = self._env.reset()
        self._task.start_trace(self._physics)
        self._obs = ts.observation
        self._k = 0
        self._ended = None
        self._last = self._vector(ts.observation)
        return self._last.copy(), {"run": self.run_name, "t": float(ts.observation["front"]["t"])}

    def step(self, action):
        from .rig import Diverged
        u = self._action(action) * self.force_bound
        if self._loops is not None:
            u = [loop(float(f), self._obs[c]) for loop, f, c in zip(self._loops, u, self._corners)]
        try:
            with self._task.callbacks(self._physics):
                ts = self._env.step([float(u[0]), float(u[1])])
        except Diverged:
            self._ended = _ENDED["diverged"]
            return self._last.copy(), self._penalty, True, False, {"t": float(self._last_t()), "ended_by": "diverged"}
        self._k += 1
        self._obs = ts.observation
        t = float(ts.observation["front"]["t"])
        info = {"t": t}
        truncated = self._k >= self.n_steps
        if truncated:
            info["ended_by"] = "time"
            self._ended = _ENDED["time"]
        obs = self._vector(ts.observation)
        self._last = obs
        r = self._reward()
        return obs.copy(), (r if math.isfinite(r) else self._penalty), False, truncated, info

    def _last_t(self) -> float:
        return float(self._physics.data.time)

    def _reward(self) -> float:
        row = self._task.last_row()
        w, g = self._weights, self._rig.gravity
        defl = np.array([row[f"{c}_z_s"] - row[f"{c}_z_u"] for c in self._corners])
        tyre = np.array([float(self._physics.tyre_forces(c, np.array([row[f"{c}_tyre_length"]]))[0])
                         for c in self._corners])
        return float(-(w.comfort * (row["heave_acc"] / g) ** 2 + w.travel * np.mean((defl / 0.1) ** 2)
                       + w.road_holding * np.mean(((tyre - self._static) / self._static) ** 2)))



def _limited(env, n_steps: int):
    return gymnasium.wrappers.TimeLimit(env, max_episode_steps=n_steps)


def make_quarter_car(**kwargs):
    """The entry point of ``afc_mujoco/QuarterCar-v0``: :class:`QuarterCarEnv` in a ``TimeLimit`` at
    its scenario's control steps (so ``env.spec.max_episode_steps`` is the scenario's)."""
    env = QuarterCarEnv(**kwargs)
    return _limited(env, env.n_steps)


def make_half_car(**kwargs):
    """The entry point of ``afc_mujoco/HalfCar-v0``: :class:`HalfCarEnv` in a ``TimeLimit`` at its
    scenario's control steps."""
    env = HalfCarEnv(**kwargs)
    return _limited(env, env.n_steps)


make_quarter_car.metadata = make_half_car.metadata = _RigGymEnv.metadata
gym_ids.register_envs()
