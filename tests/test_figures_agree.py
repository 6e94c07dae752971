"""Figures that agree (issue 24, item 6): one colour per run name in responses.png, the other
figures and the recording (afc_mujoco.palette); the headline figure on linear axes with each
run's RMS in its legends; pareto.png marking feasible, infeasible and chosen points apart."""

import types

import numpy as np
import pytest
from matplotlib.colors import to_rgb

from afc_mujoco import palette
from afc_mujoco.scenario import parse_scenario
from afc_mujoco.simulation import simulate

RUNS = ("passive", "pid", "pid_afc", "skyhook_afc", "pid_seed_gains")


@pytest.fixture(scope="module")
def result():
    sc = parse_scenario({"name": "colours", "duration": 1.0, "road": {"kind": "sine", "amplitude": 0.02},
                         "controllers": [{"kind": "passive"}, {"kind": "pid"}, {"kind": "pid_afc"},
                                         {"kind": "skyhook_afc"}, {"kind": "pid", "name": "pid_seed_gains"}]})
    res = simulate(sc)
    assert tuple(res.runs) == RUNS
    return res


def _capture(monkeypatch, module):
    """Replace ``module.png_bytes`` by one that keeps the figure (and draws it, so a layout
    error still fails)."""
    figs = []

    def keep(fig, dpi=None):
        fig.canvas.draw()
        figs.append(fig)
        return b"png"
    monkeypatch.setattr(module, "png_bytes", keep)
    return figs


def _rgb(c):
    return tuple(round(255 * v) for v in to_rgb(c))


def test_palette_is_fixed_by_name_and_distinct_in_one_result():
    assert palette.colour("pid") == palette.FIXED["pid"]
    assert palette.colour("pid_seed_gains") == palette.colour("pid_seed_gains")   # no state
    cs = palette.colours(RUNS)
    assert len(set(cs.values())) == len(RUNS)
    assert palette.colours(["pid front", "pid rear"]) == {"pid front": palette.FIXED["pid"],
                                                          "pid rear": palette.FIXED["pid"]}


def test_responses_figure_and_recording_and_palette_agree(result, monkeypatch, tmp_path):
    import rerun as rr

    from afc_mujoco import recording, report
    figs = _capture(monkeypatch, report)
    report.responses_figure(result)
    (fig,) = figs
    want = palette.colours(result.runs)
    panels = [ax for ax in fig.axes if ax.get_ylabel() in dict(report.PANELS).values()]
    assert len(panels) == 4
    for ax in panels:
        seen = {ln.get_gid(): _rgb(ln.get_color()) for ln in ax.get_lines() if ln.get_gid()}
        assert seen == want, ax.get_ylabel()

    # What the recording logs: every SeriesLines it sends, read at the call.
    logged = {}
    real = rr.SeriesLines

    def spy(*args, colors=None, names=None, **kw):
        logged[names[0]] = tuple(int(v) for v in np.asarray(colors[0])[:3])
        return real(*args, colors=colors, names=names, **kw)
    monkeypatch.setattr(rr, "SeriesLines", spy)
    recording.write_recording(tmp_path / "r.rrd", "colours", result.runs,
                              {k: r.model for k, r in result.runs.items()})
    for name in RUNS:
        assert logged[name] == want[name], name
    assert recording.run_colours(result.runs) == want


def test_force_tracking_draws_each_run_in_its_colour(result, monkeypatch):
    from afc_mujoco import report
    figs = _capture(monkeypatch, report)
    report.force_tracking_figure(result)
    (fig,) = figs
    want = palette.colours(result.runs)
    active = [n for n in RUNS if n != "passive"]
    for ax, name in zip(fig.axes, active):
        assert ax.get_title().startswith(name)
        actual = [ln for ln in ax.get_lines() if ln.get_label().startswith("actual")]
        assert _rgb(actual[0].get_color()) == want[name]


def test_headline_panels_are_linear_with_the_rms_in_the_legend(result, monkeypatch):
    from afc_mujoco import report
    figs = _capture(monkeypatch, report)
    report.responses_figure(result)
    (fig,) = figs
    labels = dict(report.PANELS)
    panels = {ax.get_ylabel(): ax for ax in fig.axes if ax.get_ylabel() in labels.values()}
    zooms = [ax for ax in fig.axes if ax.get_ylabel().startswith("zoom")]
    assert all(ax.get_yscale() == "linear" for ax in fig.axes)
    for col, label in report.PANELS:
        ax = panels[label]
        texts = [t.get_text() for t in ax.get_legend().get_texts()]
        for name, run in result.runs.items():
            assert f"{name} {report.rms(run.timeseries[col]):.3g}" in texts, (col, name, texts)
        assert ax.get_legend().get_title().get_text().startswith("RMS [")
    # The zoom strips hold only the quiet runs (under a tenth of the panel's largest peak).
    assert zooms, "the AFC runs lie under a tenth of passive in some panel"
    quiet = {col: set(report.quiet_runs(result, col)) for col, _ in report.PANELS}
    for z in zooms:
        names = {ln.get_gid() for ln in z.get_lines()}
        assert names and any(names == q for q in quiet.values()), names


def _optimise_result(chosen_meets: bool):
    """A small OptimiseResult-like object: 6 evaluations, 2 breaking the limit on body_acc_rms."""
    keys = ("body_acc_rms", "susp_defl_rms")
    pts = [(0.5, 0.03), (0.8, 0.02), (1.2, 0.015), (2.5, 0.012), (3.0, 0.011), (0.9, 0.04)]
    ev = [{"id": i, "generation": 0, "status": "ok", "x": [1.0], "F": list(p), "message": "",
           "metrics": dict(zip(keys, p))} for i, p in enumerate(pts)]
    spec = types.SimpleNamespace(objectives=list(keys), name="study",
                                 choice=types.SimpleNamespace(limits={"body_acc_rms": 2.0 if chosen_meets else 0.3}))
    study = types.SimpleNamespace(spec=spec, keys=["kp"], run_name="pid_afc")
    return types.SimpleNamespace(
        study=study, evaluations=ev, front=[0, 1, 2, 3, 4], chosen=2 if chosen_meets else 0,
        choice_note={"rule": "min", "limits_met": chosen_meets},
        verification={"runs": {"pid_afc": ev[0]["metrics"], "passive": {"body_acc_rms": 3.2, "susp_defl_rms": 0.02}}})


@pytest.mark.parametrize("meets", [True, False])
def test_pareto_marks_feasible_infeasible_and_chosen_apart(monkeypatch, meets):
    from afc_mujoco.studies.optimise import report as opt
    figs = _capture(monkeypatch, opt)
    opt.pareto_figure(_optimise_result(meets))
    (fig,) = figs
    ax = fig.axes[0]
    by_gid = {c.get_gid(): c for c in ax.collections if c.get_gid()}
    assert {"feasible", "infeasible", "chosen", "front"} <= set(by_gid)
    n_bad = 2 if meets else 6   # a limit no point meets: the least violation is chosen
    assert len(by_gid["infeasible"].get_offsets()) == n_bad
    assert len(by_gid["feasible"].get_offsets()) == 6 - n_bad
    # Distinct artists: different markers (path) or colours.
    marks = {g: (tuple(map(tuple, by_gid[g].get_paths()[0].vertices.round(3))),
                 tuple(np.round(by_gid[g].get_facecolor()[0], 3)) if len(by_gid[g].get_facecolor()) else ())
             for g in ("feasible", "infeasible", "chosen")}
    assert len(set(marks.values())) == 3
    labels = {t.get_text() for t in ax.get_legend().get_texts()}
    assert f"meets the limits ({6 - n_bad})" in labels and f"breaks a limit ({n_bad})" in labels
    chosen = by_gid["chosen"].get_label()
    assert chosen in labels
    assert ("meets the limits" in chosen) == meets and ("BREAKS the limits" in chosen) == (not meets)
    # The baselines in their runs' colours.
    passive = next(c for c in ax.collections if c.get_label() == "passive")
    assert _rgb(passive.get_edgecolor()[0]) == palette.colour("passive")
