"""Gymnasium conventions (afc_mujoco/QuarterCar-v0, afc_mujoco/HalfCar-v0) and results as library
objects (load_run without MuJoCo, load_response as python-control FRD, load_study, unwrapped phase)."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "afc_mujoco"]


def _env(**extra) -> dict:
    return dict(os.environ, MUJOCO_GL=extra.pop("MUJOCO_GL", "disable"), **extra)


def _run(args, cwd=ROOT, **env):
    return subprocess.run(args, cwd=cwd, capture_output=True, text=True, env=_env(**env), timeout=600)


# ---- results ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "step"
    p = _run(CLI + ["run", "passive_step", "--set", "duration=0.5", "--no-record", "--out", str(out)])
    assert p.returncode == 0, p.stderr
    return out


@pytest.fixture(scope="module")
def response_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("response") / "resp"
    p = _run(CLI + ["response", "scenarios/examples/response_schemes.toml", "--runs", "passive,lqr", "--lines", "10",
                    "--period", "2", "--periods", "2", "--out", str(out)])
    assert p.returncode == 0, p.stderr
    return out


def test_load_run_reads_files_only_without_importing_mujoco(run_folder):
    code = f"""
import sys, time
from afc_mujoco.results import load_run
t0 = time.perf_counter()
r = load_run({str(run_folder)!r})
dt = time.perf_counter() - t0
assert "mujoco" not in sys.modules and "dm_control" not in sys.modules, "MuJoCo imported"
run = r.runs["passive"]
rig = dict(run.rig)                         # from the manifest: still no MuJoCo
assert "mujoco" not in sys.modules, "rig compiled"
from afc_mujoco.rig.contract import RigParams
model = run.model                          # compiled now, on first access
assert "mujoco" in sys.modules and run.model is model
assert RigParams.from_model(model).as_dict() == rig, (rig, RigParams.from_model(model).as_dict())
print("ok", round(dt, 3))
"""
    p = _run([sys.executable, "-c", code])
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("ok "), p.stdout


def test_load_run_compiles_lazily_where_the_manifest_has_no_rig(run_folder, tmp_path):
    from afc_mujoco.results import load_run
    import shutil
    folder = tmp_path / "old"
    shutil.copytree(run_folder, folder)
    m = json.loads((folder / "manifest.json").read_text())
    m.pop("rig", None)
    for r in m["runs"].values():
        r.pop("rig", None)
    (folder / "manifest.json").write_text(json.dumps(m))
    fresh, old = load_run(run_folder).runs["passive"], load_run(folder).runs["passive"]
    assert old.rig == fresh.rig and old.rig["sprung_mass"] > 0


def test_load_run_names_the_reader_of_a_response_folder(response_folder):
    from afc_mujoco.results import RunFolderError, load_run
    with pytest.raises(RunFolderError) as info:
        load_run(response_folder)
    assert str(info.value) == (f"{response_folder}: this is a response folder (written by `afc-mujoco response`, its "
                               "manifest.json says), not a run folder; load_run reads what `afc-mujoco run` writes "
                               "(read it with afc_mujoco.results.load_response)")


def test_load_response_gives_frequency_response_data_for_bode_plot(response_folder):
    import control
    import matplotlib
    matplotlib.use("Agg")
    from afc_mujoco.results import load_response
    responses = load_response(response_folder)
    assert set(responses) == {"passive", "lqr"}
    assert set(responses["passive"]) == {"body_acc", "susp_defl", "dynamic_tyre_load"}
    h = responses["passive"]["body_acc"]
    assert isinstance(h, control.FrequencyResponseData)
    with open(response_folder / "response.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if (r["run"], r["quantity"], r["source"]) == ("passive", "body_acc",
                                                                                         "measured")]
    np.testing.assert_allclose(h.omega, 2 * np.pi * np.array([float(r["frequency_hz"]) for r in rows]))
    mag = np.abs(h.frdata).reshape(-1) if hasattr(h, "frdata") else np.abs(h.fresp).reshape(-1)
    np.testing.assert_allclose(mag, [float(r["magnitude"]) for r in rows], rtol=1e-12)
    plot = control.bode_plot([responses["passive"]["body_acc"], responses["lqr"]["body_acc"]])
    assert plot is not None
    analytic = load_response(response_folder, source="analytic")
    assert len(analytic["passive"]["body_acc"].omega) > len(h.omega)
    with pytest.raises(ValueError, match="source must be 'measured' or 'analytic'"):
        load_response(response_folder, source="model")


def test_response_phase_is_unwrapped_in_the_csv(response_folder):
    with open(response_folder / "response.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    curves: dict = {}
    for r in rows:
        curves.setdefault((r["run"], r["quantity"], r["source"]), []).append(
            (float(r["frequency_hz"]), float(r["phase_deg"])))
    assert len(curves) == 2 * 3 * 2
    for key, pts in curves.items():
        f, ph = np.array(pts).T
        assert np.all(np.diff(f) > 0), key
        assert np.max(np.abs(np.diff(ph))) < 180.0, key
    # the suspension deflection's phase falls through -180 deg: unwrapped, it goes on below
    assert min(p for _, p in curves[("passive", "susp_defl", "analytic")]) < -180.0


def test_phase_deg_unwraps_along_frequency():
    from afc_mujoco.response import phase_deg
    w = np.linspace(0.1, 10, 200)
    h = 1.0 / (1j * w + 1) ** 4            # phase 0 .. -360 deg
    ph = phase_deg(h)
    assert np.max(np.abs(np.diff(ph))) < 180.0 and ph[-1] < -300.0
    assert np.max(np.abs(np.diff(np.degrees(np.angle(h))))) > 180.0   # wrapped, as before


SWEEP_SCENARIO = """
name = "tiny"
duration = 0.3
[road]
kind = "sine"
amplitude = 0.02
frequency = 1.5
ramp_time = 0.1
[[controllers]]
kind = "passive"
[[controllers]]
kind = "skyhook"
"""

SWEEP = """
name = "tiny_sweep"
scenario = "tiny.toml"
[grid]
"rig.sprung_mass" = [250, 330]
"""


def test_load_study_reads_a_sweep_table_and_load_run_names_it(tmp_path):
    from afc_mujoco.results import RunFolderError, load_run, load_study
    (tmp_path / "tiny.toml").write_text(SWEEP_SCENARIO)
    (tmp_path / "sweep.toml").write_text(SWEEP)
    out = tmp_path / "out"
    p = _run(CLI + ["sweep", "sweep.toml", "--executor", "serial", "--out", str(out), "--no-progress"], cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    study = load_study(out)
    assert study.command == "sweep"
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(study.columns) == list(rows[0])
    numeric = [c for c in study.columns if study.columns[c].dtype == float]
    assert numeric and len(study.columns[numeric[0]]) == len(rows) == 4
    with pytest.raises(RunFolderError, match=r"this is a sweep folder .*\(read it with afc_mujoco\.results\.load_study\)$"):
        load_run(out)
    with pytest.raises(RunFolderError, match=r"not a sweep or league folder; load_study reads"):
        load_study(_response_like(tmp_path))


def _response_like(tmp_path) -> Path:
    d = tmp_path / "resp"
    d.mkdir()
    (d / "manifest.json").write_text(json.dumps({"command": "response"}))
    return d


# ---- gymnasium ---------------------------------------------------------------------------

try:
    import gymnasium as gym
except ImportError:  # the optional extra gym
    gym = None
pytestmark_gym = pytest.mark.skipif(gym is None, reason="needs gymnasium (the extra gym)")

SHORT = ["duration=0.3"]


def _checked(env):
    from gymnasium.utils.env_checker import check_env
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    return [str(w.message) for w in caught]


@pytestmark_gym
def test_quarter_car_passes_check_env_without_warnings_with_bounded_spaces():
    import afc_mujoco  # noqa: F401  (registers the ids)
    env = gym.make("afc_mujoco/QuarterCar-v0", scenario="lqr_hinf_iso8608", overrides=SHORT)
    assert _checked(env) == []
    space = env.observation_space
    assert space.shape == (6,) and np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
    rig = env.unwrapped.rig_env.physics.rig
    assert space.high[4] == 0.5 and space.high[3] == 0.5 + 1.0 and space.high[2] == 2.0   # road, body, defl [m]
    assert space.high[0] == pytest.approx((rig.k_s * 2 + rig.k_t + env.unwrapped.force_bound) / rig.unsprung_mass)
    assert env.spec.max_episode_steps == 300
    obs, info = env.reset(seed=3)
    assert info["t"] == 0.0 and obs in space
    obs, _, _, _, info = env.step(np.zeros(1, np.float32))
    assert info["t"] == pytest.approx(0.001) and obs in space
    env.close()


@pytestmark_gym
def test_random_road_is_reproducible_per_seed_and_differs_across_seeds():
    from afc_mujoco.gym_env import QuarterCarEnv
    env = QuarterCarEnv(scenario="lqr_hinf_iso8608", overrides=SHORT, random_road=True)

    def road(seed):
        _, info = env.reset(seed=seed)
        z = []
        while True:
            obs, _, terminated, truncated, _ = env.step(np.zeros(1))
            z.append(obs[4])
            if terminated or truncated:
                return np.array(z)

    a, b, c = road(1), road(1), road(2)
    np.testing.assert_array_equal(a, b)
    assert np.max(np.abs(a - c)) > 1e-4
    fixed = QuarterCarEnv(scenario="lqr_hinf_iso8608", overrides=SHORT)
    fixed.reset(seed=1)
    o1 = [fixed.step(np.zeros(1))[0][4] for _ in range(50)]
    fixed.reset(seed=2)
    o2 = [fixed.step(np.zeros(1))[0][4] for _ in range(50)]
    assert o1 == o2          # without random_road the road is the scenario's


@pytestmark_gym
@pytest.mark.parametrize("kwargs, message", [
    ({"render_mode": "human"}, "QuarterCarEnv: render_mode must be None or 'rgb_array', got 'human'"),
    ({"scenario": "passive_step", "random_road": True},
     "QuarterCarEnv: random_road=True needs a random road (a kind with a seed: iso8608); the road of scenario "
     "'passive_step' is 'step', the same every episode"),
])
@pytestmark_gym
def test_bad_arguments_are_refused_naming_the_argument(kwargs, message):
    from afc_mujoco.gym_env import QuarterCarEnv
    with pytest.raises(ValueError) as info:
        QuarterCarEnv(**{"scenario": "lqr_hinf_iso8608", "overrides": SHORT, **kwargs})
    assert str(info.value) == message


@pytestmark_gym
def test_rgb_array_without_gl_is_one_line():
    from afc_mujoco.gym_env import QuarterCarEnv
    if os.environ.get("MUJOCO_GL") != "disable":
        pytest.skip("a GL backend is configured in this process")
    with pytest.raises(RuntimeError) as info:
        QuarterCarEnv(scenario="lqr_hinf_iso8608", overrides=SHORT, render_mode="rgb_array")
    assert str(info.value) == ("QuarterCarEnv: render_mode='rgb_array' needs OpenGL, and MUJOCO_GL=disable: set "
                               "MUJOCO_GL=egl (headless) or glfw (a display) before importing afc_mujoco")


@pytestmark_gym
def test_rgb_array_renders_with_egl():
    code = """
import warnings, numpy as np, gymnasium as gym
from gymnasium.utils.env_checker import check_env
try:
    env = gym.make("afc_mujoco:afc_mujoco/QuarterCar-v0", overrides=["duration=0.05"], render_mode="rgb_array")
except RuntimeError as exc:
    print("NOGL", exc); raise SystemExit(0)
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    check_env(env.unwrapped)
env.reset(seed=0)
frame = env.render()
assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3 and frame.std() > 1, frame.shape
print("FRAME", frame.shape, [str(w.message) for w in caught])
"""
    p = _run([sys.executable, "-c", code], MUJOCO_GL="egl")
    assert p.returncode == 0, p.stderr
    if p.stdout.startswith("NOGL"):
        pytest.skip(f"no EGL here: {p.stdout.strip()}")
    assert p.stdout.strip() == "FRAME (480, 480, 3) []", p.stdout


@pytestmark_gym
def test_package_import_registers_without_importing_gymnasium_or_mujoco():
    code = """
import sys, time
import afc_mujoco
assert "gymnasium" not in sys.modules and "mujoco" not in sys.modules, "imported at package import"
import gymnasium as gym                      # after the package: registered when gymnasium is imported
assert "afc_mujoco/QuarterCar-v0" in gym.registry and "afc_mujoco/HalfCar-v0" in gym.registry
assert "mujoco" not in sys.modules
env = gym.make("afc_mujoco:afc_mujoco/QuarterCar-v0", overrides=["duration=0.2"])
t0 = time.perf_counter()
env = gym.make("afc_mujoco:afc_mujoco/QuarterCar-v0", overrides=["duration=0.2"])
print("warm", round(time.perf_counter() - t0, 3), env.spec.max_episode_steps)
"""
    p = _run([sys.executable, "-c", code])
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("warm ") and p.stdout.split()[-1] == "200", p.stdout
    first = """
import gymnasium as gym
env = gym.make("afc_mujoco:afc_mujoco/QuarterCar-v0", overrides=["duration=0.2"])
print(env.spec.max_episode_steps)
"""
    p = _run([sys.executable, "-c", first])
    assert p.returncode == 0 and p.stdout.strip() == "200", p.stderr


@pytestmark_gym
def test_half_car_env_passes_check_env_and_runs_an_episode():
    env = gym.make("afc_mujoco:afc_mujoco/HalfCar-v0", overrides=SHORT)
    assert _checked(env) == []
    assert env.action_space.shape == (2,) and env.observation_space.shape == (12,)
    assert env.spec.max_episode_steps == 300
    obs, info = env.reset(seed=0)
    assert info["run"] == "skyhook"
    n, total = 0, 0.0
    while True:
        obs, r, terminated, truncated, info = env.step(np.full(2, 0.1, np.float32))
        n, total = n + 1, total + r
        assert obs in env.observation_space
        if terminated or truncated:
            break
    assert truncated and not terminated and n == 300 and np.isfinite(total) and total < 0
    from gymnasium.error import ResetNeeded
    with pytest.raises(ResetNeeded, match=r"^HalfCarEnv\.step: the episode was truncated"):
        env.unwrapped.step(np.zeros(2))
    with pytest.raises(ValueError, match=r"^HalfCarEnv\.step: action must be a finite real array of shape \(2,\)"):
        env.reset()
        env.unwrapped.step(np.zeros(1))
    from afc_mujoco.gym_env import HalfCarEnv
    with pytest.raises(ValueError, match="HalfCarEnv: scenario 'lqr_hinf_iso8608' is a quarter car"):
        HalfCarEnv("lqr_hinf_iso8608", overrides=SHORT)
