"""The seed's headline with the hydraulic strut and its force loop at 1 kHz, and
the strut's force-tracking targets.  The scenarios are the shipped files: their
``pid`` and ``lqr`` runs carry the gains the league tuned
(``afc-mujoco league scenarios/league/default.toml``), ``pid_seed_gains`` the
seed's printed PID gains."""

import pytest

from afc_mujoco import assets
from afc_mujoco.scenario import load_scenario
from afc_mujoco.simulation import simulate

SEED = assets.scenarios_dir() / "seed"
SCHEMES = ("pid_afc", "skyhook_afc")


def _reductions(name, baseline="pid"):
    res = simulate(load_scenario(SEED / f"{name}.toml"))
    m = {k: r.metrics for k, r in res.runs.items()}
    out = {}
    for scheme in SCHEMES:
        for key in ("body_acc_rms", "body_disp_rms"):
            out[(scheme, key)] = (100 * (1 - m[scheme][key] / m["passive"][key]),
                                  100 * (1 - m[scheme][key] / m[baseline][key]))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", ["headline_hydraulic_sine_1p5hz_3p5cm", "headline_hydraulic_sine_0p8hz_1p25cm"])
@pytest.mark.parametrize("baseline", ["pid", "lqr", "pid_seed_gains"])
def test_afc_schemes_meet_the_headline_on_the_seed_sines(name, baseline):
    """>= 70 % reduction against passive and >= 50 % against the baseline, RMS body
    acceleration and displacement.  Measured (1.5 Hz 3.5 cm / 0.8 Hz 1.25 cm): vs
    passive 97.5-99.9 %; vs the league-tuned PID 73.5-87.8 % / 96.1-98.4 % (the
    least: pid_afc's displacement on the 1.5 Hz sine, 23.5 points of margin); vs the
    tuned LQR 94.2-99.7 %; vs the seed's printed gains 97.1-99.8 %.  The league
    itself (scenarios/league/default.toml) judges over nine roads under a tyre-load
    limit these AFC settings break on rough roads: there the claim does not hold."""
    for (scheme, key), (vs_passive, vs_base) in _reductions(name, baseline).items():
        assert vs_passive >= 70.0, (scheme, key, vs_passive)
        assert vs_base >= 50.0, (scheme, key, baseline, vs_base)


@pytest.mark.xfail(strict=True, reason=(
    "target out of reach with this strut: the 4 cm bump's 50 ms edges move the road at up to 1.5 m/s, "
    "the 3 mm spool passes 1.0 m/s of stroke speed at no load; while it saturates the strut transmits "
    "the edge (measured: pid_afc body acc -2 % / disp -112 % vs passive, skyhook_afc acc +5 % / disp +19 %)"))
def test_afc_schemes_meet_the_headline_on_the_4cm_bump():
    for (scheme, key), (vs_passive, vs_pid) in _reductions("headline_hydraulic_bump_4cm").items():
        assert vs_passive >= 70.0 and vs_pid >= 50.0, (scheme, key, vs_passive, vs_pid)


@pytest.mark.slow
def test_hydraulic_force_tracking_targets():
    """Body free, road still: RMS error <= 10 % on the 1.5 Hz +-1 kN sine and
    <= 20 % on the 0.5-10 Hz chirp (measured 4.6 % and 15.7 %), phase lag at 1
    and 5 Hz from the chirp within 10 degrees (measured 2.0 and 0.8)."""
    res = simulate(load_scenario(SEED / "ch5_force_tracking_hydraulic.toml",
                                 ["controllers.square_1hz.amplitude=0", "controllers.sawtooth_1hz.amplitude=0"]))
    assert res.runs["sine_1p5hz"].metrics["force_track_rms_rel"] <= 0.10
    chirp = res.runs["chirp_0p5_10hz"].metrics
    assert chirp["force_track_rms_rel"] <= 0.20
    assert abs(chirp["force_phase_lag_1hz"]) < 10 and abs(chirp["force_phase_lag_5hz"]) < 10


@pytest.mark.slow
def test_pneumatic_force_tracking():
    """The laboratory rig's cylinder, +-300 N: the sine within 5 % and the chirp
    within 20 % (measured 0.8 % and 8.3 %)."""
    res = simulate(load_scenario(SEED / "ch7_force_tracking_pneumatic.toml",
                                 ["controllers.square_1hz.amplitude=0", "controllers.sawtooth_1hz.amplitude=0"]))
    assert res.runs["sine_1p5hz"].metrics["force_track_rms_rel"] <= 0.05
    assert res.runs["chirp_0p5_10hz"].metrics["force_track_rms_rel"] <= 0.20
