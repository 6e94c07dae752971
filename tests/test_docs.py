"""The documentation's examples are true: the annotated scenario of
scenarios/README.md validates as written, and the README's "Extending" recipes
(a controller, a road) work when copied."""

import re
import tomllib
from pathlib import Path

import pytest

from afc_mujoco.scenario import parse_scenario

ROOT = Path(__file__).resolve().parents[1]


def _blocks(path: Path, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", path.read_text(), flags=re.S)


def test_the_annotated_scenario_of_the_format_section_validates():
    text = (ROOT / "scenarios" / "README.md").read_text()
    fmt = text[text.index("## Format"):]
    block = re.search(r"```toml\n(.*?)```", fmt, flags=re.S).group(1)
    sc = parse_scenario(tomllib.loads(block), source="scenarios/README.md (Format)", base_dir=ROOT / "scenarios")
    assert sc.actuator.kind == "hydraulic" and [c.kind for c in sc.controllers] == ["passive", "pid_afc"]


def _extending_snippet(title: str) -> str:
    text = (ROOT / "README.md").read_text()
    part = text[text.index("## Extending"):]
    part = part[part.index(title):]
    return re.search(r"```python\n(.*?)```", part, flags=re.S).group(1)


def test_the_extending_controller_recipe_follows_the_protocol():
    """The recipe's class registers, validates its parameters and maps an
    observation to a force (as the loop calls it)."""
    from afc_mujoco import build
    from afc_mujoco.controllers import CONTROLLERS
    code = _extending_snippet("A controller")
    namespace: dict = {}
    try:
        exec(compile(code, "README.md (Extending: a controller)", "exec"), namespace)
        cls = namespace["MySkyhook"]
        assert CONTROLLERS[cls.kind] is cls
        sc = parse_scenario({"name": "extending", "duration": 0.1, "road": {"kind": "step"},
                             "controllers": [{"kind": "passive"}]})
        ctrl = cls(cls.Params(c_sky=2000.0), build.controller_context(sc))
        ctrl.reset()
        obs = {"t": 0.0, "body_acc": 1.0, "wheel_acc": 0.0, "susp_defl": 0.0, "body_disp": 0.0,
               "road_disp": 0.0, "f_act": 0.0}
        f1 = ctrl(obs)
        f2 = ctrl(obs)
        assert f1 == pytest.approx(-2000.0 * 1.0 * 1e-3) and f2 == pytest.approx(2 * f1)
        with pytest.raises(Exception):
            cls.Params(c_sky=-1.0)
    finally:
        CONTROLLERS.pop("my_skyhook", None)


def test_the_extending_road_recipe_runs():
    from afc_mujoco import roads
    code = _extending_snippet("A road")
    namespace: dict = {}
    try:
        exec(compile(code, "README.md (Extending: a road)", "exec"), namespace)
        kind = next(k for k, c in roads.ROAD_KINDS.items() if c is namespace.get("Ramp"))
        road = roads.make_road(kind, {"slope": 0.01}, seed=None)
        import numpy as np
        z, zd, zdd = road(np.array([0.0, 1.0, 2.0]))
        assert z.tolist() == [0.0, 0.01, 0.02] and zd.tolist() == [0.01] * 3 and zdd.tolist() == [0.0] * 3
    finally:
        for k in [k for k, c in roads.ROAD_KINDS.items() if c is namespace.get("Ramp")]:
            roads.ROAD_KINDS.pop(k)
