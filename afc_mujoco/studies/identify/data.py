"""The identification data: each road simulated, sampled at the DAQ rate with sensor noise, lagged into pairs."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ...intelligent import Normaliser
from .config import INPUTS, IdentifyStudy

__all__ = ["RoadData", "record_dataset", "lagged", "road_pairs", "Dataset", "build_dataset"]

@dataclass
class RoadData:
    """One road's record at the DAQ rate: clean and measured [z_r, body_acc, susp_defl]."""

    name: str
    t: np.ndarray          # (N,) [s]
    clean: np.ndarray      # (N, 3) simulated values [m, m/s², m]
    measured: np.ndarray   # (N, 3) with sensor noise
    n_train: int           # pairs 0..n_train-1 train, the rest is held out
    test_only: bool = False

    @property
    def n_pairs(self) -> int:
        return self.t.size - 1


def record_dataset(study: IdentifyStudy, log: Callable[[str], None] = lambda s: None) -> list[RoadData]:
    """Simulate each road's scenario and sample it with sensor noise."""
    from ...simulation import simulate_run
    out = []
    std = study.noise.std()
    for i, (road, sc) in enumerate(zip(study.data.roads, study.scenarios)):
        index = 0 if road.run is None else sc.run_names().index(road.run)
        log(f"recording {road.name}: {sc.name}, run {sc.run_names()[index]}, {sc.duration:g} s")
        ts = simulate_run(sc, index).timeseries
        step = int(round(study.data.sample_time / sc.sim.control_timestep))
        clean = np.column_stack([ts[c][::step] for c in INPUTS])
        rng = np.random.default_rng([study.seed, i])
        measured = clean + rng.standard_normal(clean.shape) * std
        n_pairs = clean.shape[0] - 1
        n_train = 0 if road.test_only else int(math.floor((1.0 - study.data.test_fraction) * n_pairs))
        out.append(RoadData(road.name, ts["t"][::step].copy(), clean, measured, n_train, road.test_only))
    return out


def lagged(inputs: np.ndarray, outputs: np.ndarray, lag: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Regressors at k - lag and targets at k: X[j] = inputs[j], Y[j] = outputs[j + lag].

    inputs (N, n_in), outputs (N, n_out) sampled at the same instants; returns
    (N - lag, n_in), (N - lag, n_out).
    """
    inputs, outputs = np.atleast_2d(inputs), np.atleast_2d(outputs)
    if inputs.shape[0] != outputs.shape[0] or lag < 1 or inputs.shape[0] <= lag:
        raise ValueError(f"lagged: need equal lengths > lag >= 1, got {inputs.shape}, {outputs.shape}, lag {lag}")
    return inputs[:-lag], outputs[lag:]


def road_pairs(road: RoadData, clean: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(X, Y) of every pair of a road: measured (or noise-free) signals at k-1, outputs at k."""
    z = road.clean if clean else road.measured
    return lagged(z, z[:, 1:])


@dataclass
class Dataset:
    roads: list[RoadData]
    X: np.ndarray          # training regressors (p, 3)
    Y: np.ndarray          # training targets (p, 2)
    in_norm: Normaliser
    out_norm: Normaliser


def _range(a: np.ndarray, margin: float) -> Normaliser:
    lo, hi = a.min(0), a.max(0)
    span = np.where(hi > lo, hi - lo, 1.0)
    return Normaliser(lo - margin * span, hi + margin * span)


def build_dataset(roads: list[RoadData], margin: float = 0.1) -> Dataset:
    """Training pairs of every road and the normalisation ranges from them."""
    xs, ys = [], []
    for r in roads:
        X, Y = road_pairs(r)
        xs.append(X[:r.n_train])
        ys.append(Y[:r.n_train])
    X, Y = np.vstack(xs), np.vstack(ys)
    return Dataset(roads, X, Y, _range(X, margin), _range(Y, margin))
