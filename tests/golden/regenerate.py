"""Regenerate the golden metrics of the regression tests -- on purpose only.

    python tests/golden/regenerate.py                 # rewrites tests/golden/metrics.json
    python tests/golden/regenerate.py seed/X.toml ... # only these cases; the others kept

Run it when a change is *meant* to move the numbers (say why in the commit);
never to make a failing regression test pass without knowing why it failed.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

HERE = Path(__file__).resolve().parent
GOLDEN = HERE / "metrics.json"

#: Scenario (relative to scenarios/) -> overrides: every shipped seed figure,
#: shortened to 3 s so the regression suite stays quick.
CASES = {
    "seed/ch7_fig11_sine_1p5hz_3p5cm_utm_rig.toml": ["duration=3"],
    "seed/ch7_fig11_sine_1p5hz_3p5cm_alleyne_hedrick.toml": ["duration=3"],
    "seed/ch7_fig12_sine_0p8hz_1p25cm_utm_rig.toml": ["duration=3"],
    "seed/ch7_fig12_sine_0p8hz_1p25cm_alleyne_hedrick.toml": ["duration=3"],
    "seed/appA_bump_4cm_pid_afc_alleyne_hedrick.toml": ["duration=3"],
    "seed/appA_bump_4cm_pid_afc_utm_rig.toml": ["duration=3"],
    "seed/headline_hydraulic_sine_1p5hz_3p5cm.toml": ["duration=3"],
    "seed/headline_hydraulic_bump_4cm.toml": ["duration=3"],
    "seed/ch5_force_tracking_hydraulic.toml": ["duration=3"],
    "seed/ch7_force_tracking_pneumatic.toml": ["duration=3"],
    "seed/ch3_fig8_12_three_bumps_hydraulic.toml": ["duration=3"],
    "seed/ch6_fig5_bang_bang_8cm_hydraulic.toml": ["duration=3"],
    "seed/ch7_sanafc_fig11_sine_1p5hz_3p5cm_pneumatic.toml": ["duration=3"],
    "seed/ch7_sanafc_fig12_sine_0p8hz_1p25cm_pneumatic.toml": ["duration=3"],
    "seed/ch2_bump_4cm_flafc_hydraulic.toml": ["duration=3"],
    "seed/ch2_bump_4cm_flafc_ideal.toml": ["duration=3"],
    "seed/ch5_step_6cm_af_afc_hydraulic.toml": ["duration=3"],
}


def compute(case: str) -> dict:
    from afc_mujoco import assets
    from afc_mujoco.scenario import load_scenario
    from afc_mujoco.simulation import simulate
    res = simulate(load_scenario(assets.scenarios_dir() / case, CASES[case]))
    return {name: run.metrics for name, run in res.runs.items()}


def main(only: list[str] | None = None) -> int:
    doc = {"note": "golden metrics; regenerate with: python tests/golden/regenerate.py", "cases": {}}
    unknown = [c for c in only or () if c not in CASES]
    if unknown:
        print(f"unknown case(s) {unknown}; known: {', '.join(CASES)}", file=sys.stderr)
        return 2
    if only:
        doc["cases"] = json.loads(GOLDEN.read_text())["cases"]
    for case in CASES:
        if only and case not in only:
            continue
        print(f"running {case}", file=sys.stderr)
        doc["cases"][case] = {"overrides": CASES[case], "runs": compute(case)}
    tmp = GOLDEN.with_suffix(".tmp")
    tmp.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    tmp.replace(GOLDEN)
    print(f"wrote {GOLDEN}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
