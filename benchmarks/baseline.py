"""What the rig benchmarks share: best-of-N timing and the bare-physics baseline."""

from __future__ import annotations

import time

import mujoco
import numpy as np
from mujoco import rollout


def best(fn, repeat: int) -> float:
    """The shortest wall time [s] of ``repeat`` calls of ``fn``."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def bare_rollout(model: mujoco.MjModel, n_steps: int):
    """A callable that runs ``n_steps`` of ``model`` in ``mujoco.rollout`` from
    its initial state with zero controls: the physics alone, no Python per step."""
    data = mujoco.MjData(model)
    state0 = np.empty((1, mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)))
    mujoco.mj_getState(model, data, state0[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    ctrl = np.zeros((1, n_steps, model.nu))
    return lambda: rollout.rollout(model, data, state0, ctrl)
