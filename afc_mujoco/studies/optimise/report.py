"""An optimisation's outputs: evaluations.csv, pareto_front.csv, pareto.png, chosen_scenario.toml,
metrics.json, report.md, manifest.json."""

from __future__ import annotations

from pathlib import Path

from ...fileio import csv_text, json_text, png_bytes, pyplot
from ...staging import write_folder
from ...metrics import METRIC_KEYS, metric_unit
from ..sweep.report import axis_label
from ..common import manifest_base
from .run import OptimiseResult

__all__ = ["evaluations_csv", "front_csv", "feasible", "pareto_figure", "metrics_document", "report_markdown",
           "write_optimise_outputs"]

def evaluations_csv(res: OptimiseResult) -> str:
    st = res.study
    obj = [f"f_{m}" for m in st.spec.objectives]
    head = ["id", "generation", "status", *st.keys, *obj, *METRIC_KEYS, "message"]
    rows = [[e["id"], e["generation"], e["status"], *e["x"], *e["F"],
             *[(e["metrics"] or {}).get(k) for k in METRIC_KEYS], e["message"]] for e in res.evaluations]
    return csv_text(head, rows)


def front_csv(res: OptimiseResult) -> str:
    st = res.study
    head = ["id", "generation", "chosen", *st.keys, *METRIC_KEYS]
    rows = [[e["id"], e["generation"], int(e["id"] == res.chosen), *e["x"], *[e["metrics"][k] for k in METRIC_KEYS]]
            for e in (res.evaluations[i] for i in res.front)]
    return csv_text(head, rows)


def feasible(metrics: dict, limits: dict) -> bool:
    """Whether one evaluation's metrics meet every limit of the choice (``metric <= limit``)."""
    return all(metrics[k] <= lim for k, lim in limits.items())


def pareto_figure(res: OptimiseResult) -> bytes:
    """PNG bytes: each pair of objectives, the evaluations that meet the choice's limits (filled
    dots) and those that break one (grey crosses), the Pareto front ringed, the chosen point a star
    (green when it meets the limits, red-edged and said so in the legend when no front point does),
    the baseline runs in their :mod:`afc_mujoco.palette` colours, the limits dotted."""
    from ...palette import mpl_colours
    plt = pyplot()
    st, objs = res.study, res.study.spec.objectives
    pairs = [(a, b) for i, a in enumerate(objs) for b in objs[i + 1:]]
    fig, axes = plt.subplots(1, len(pairs), figsize=(5.2 * len(pairs), 4.6), squeeze=False)
    limits = dict(st.spec.choice.limits)
    ok = [e for e in res.evaluations if e["status"] == "ok"]
    good = [e for e in ok if feasible(e["metrics"], limits)]
    bad = [e for e in ok if not feasible(e["metrics"], limits)]
    fr = [res.evaluations[i] for i in res.front]
    ch = res.evaluations[res.chosen]
    met = feasible(ch["metrics"], limits)
    base = {n: m for n, m in res.verification["runs"].items() if n != st.run_name}
    base_colour = mpl_colours(base)
    rule = res.choice_note["rule"]
    for ax, (a, b) in zip(axes[0], pairs):
        ax.scatter([e["metrics"][a] for e in good], [e["metrics"][b] for e in good], s=14, c="tab:blue", alpha=0.55,
                   marker="o", gid="feasible",
                   label=(f"meets the limits ({len(good)})" if limits else f"evaluated ({len(good)}, no limits)"))
        if bad:
            ax.scatter([e["metrics"][a] for e in bad], [e["metrics"][b] for e in bad], s=16, c="0.6",
                       marker="x", linewidths=0.9, gid="infeasible", label=f"breaks a limit ({len(bad)})")
        ax.scatter([e["metrics"][a] for e in fr], [e["metrics"][b] for e in fr], s=44, facecolors="none",
                   edgecolors="k", linewidths=0.9, gid="front", label=f"Pareto front ({len(fr)})")
        if met:
            ax.scatter([ch["metrics"][a]], [ch["metrics"][b]], s=230, marker="*", c="tab:green", edgecolors="k",
                       linewidths=0.8, zorder=5, gid="chosen",
                       label=f"chosen ({rule})" + (": meets the limits" if limits else ""))
        else:
            ax.scatter([ch["metrics"][a]], [ch["metrics"][b]], s=230, marker="*", c="white", edgecolors="tab:red",
                       linewidths=1.8, zorder=5, gid="chosen",
                       label=f"chosen ({rule}): BREAKS the limits")   # no front point meets them
        for (n, m), mk in zip(base.items(), "sD^v<>"):
            ax.scatter([m[a]], [m[b]], s=60, marker=mk, facecolors="none", edgecolors=base_colour[n],
                       linewidths=1.4, label=n)
        for k, lim in st.spec.choice.limits.items():
            if k == a:
                ax.axvline(lim, color="tab:red", linestyle=":", linewidth=1)
            if k == b:
                ax.axhline(lim, color="tab:red", linestyle=":", linewidth=1)
        # Zoom on the front, the baselines and the limits (diverging-but-finite runs can sit
        # orders of magnitude away); the count left out is in the title.
        for setlim, key in ((ax.set_xlim, a), (ax.set_ylim, b)):
            vals = [e["metrics"][key] for e in fr] + [m[key] for m in base.values()] + \
                   [lim for k, lim in st.spec.choice.limits.items() if k == key]
            lo, hi = min(vals), max(vals)
            pad = 0.08 * (hi - lo if hi > lo else abs(hi) or 1.0)
            setlim(lo - pad, hi + pad)
        xl, yl = ax.get_xlim(), ax.get_ylim()
        n_out = sum(1 for e in ok if not (xl[0] <= e["metrics"][a] <= xl[1] and yl[0] <= e["metrics"][b] <= yl[1]))
        ax.set_title(f"{n_out} evaluated point(s) outside the axes" if n_out else "", fontsize=8)
        ax.set_xlabel(axis_label(a, metric_unit(a)))
        ax.set_ylabel(axis_label(b, metric_unit(b)))
        ax.grid(True, alpha=0.3)
    # Below the axes: inside, it covered the front's corner (where the chosen point often is).
    axes[0][0].legend(loc="upper left", bbox_to_anchor=(0.0, -0.14), ncol=2, fontsize=7, frameon=False)
    fig.suptitle(f"{st.spec.name}: NSGA-II over {', '.join(st.keys)} of run {st.run_name!r} "
                 f"(front of all evaluations; dotted: limits)", fontsize=9)
    fig.set_figheight(5.4)
    fig.tight_layout()
    return png_bytes(fig)


def _point(res: OptimiseResult, i: int) -> dict:
    e = res.evaluations[i]
    return {"id": e["id"], "generation": e["generation"], "gains": dict(zip(res.study.keys, e["x"])),
            "objectives": {m: e["metrics"][m] for m in res.study.spec.objectives}}


def metrics_document(res: OptimiseResult) -> dict:
    st = res.study
    n_fail = sum(1 for e in res.evaluations if e["status"] != "ok")
    chosen = _point(res, res.chosen)
    chosen["metrics"] = res.evaluations[res.chosen]["metrics"]
    return {"study": st.spec.name, "scenario": str(st.scenario_path), "run": st.run_name, "controller": st.run_kind,
            "variables": [v.model_dump() for v in st.spec.variables], "objectives": st.spec.objectives,
            "nsga2": {"population": st.spec.population, "generations": st.spec.generations, "seed": st.spec.seed},
            "evaluations": len(res.evaluations), "failed": n_fail, "penalty": st.spec.penalty,
            "failures": [{"id": e["id"], "gains": dict(zip(st.keys, e["x"])), "message": e["message"]}
                         for e in res.evaluations if e["status"] != "ok"],
            "front": [_point(res, i) for i in res.front], "chosen": chosen, "choice": res.choice_note,
            "verification": res.verification}


def report_markdown(res: OptimiseResult) -> str:
    st, objs = res.study, res.study.spec.objectives
    doc = metrics_document(res)
    lines = [f"# {st.spec.name}: NSGA-II over the gains of {st.run_name!r}", "", st.spec.description, "",
             f"{doc['evaluations']} evaluations ({doc['failed']} failed, penalised), population "
             f"{st.spec.population}, {st.spec.generations} generations, seed {st.spec.seed}; "
             f"front of {len(res.front)} points.", "",
             "## Pareto front", "", "| id | " + " | ".join(st.keys) + " | " + " | ".join(objs) + " |",
             "|---:|" + "---:|" * (len(st.keys) + len(objs))]
    for p in doc["front"]:
        star = " ★" if p["id"] == res.chosen else ""
        lines.append(f"| {p['id']}{star} | " + " | ".join(f"{v:.4g}" for v in p["gains"].values()) + " | "
                     + " | ".join(f"{v:.4g}" for v in p["objectives"].values()) + " |")
    note = res.choice_note
    rule = (f"least {note['metric']} with " + (", ".join(f"{k} <= {v:g}" for k, v in note["limits"].items()) or "no limits")
            + ("" if note.get("limits_met", True) else f" ({note['note']})")) if note["rule"] == "min" \
        else "nearest the ideal point (objectives scaled over the front)"
    lines += ["", f"Chosen (★): {rule}.", "", "## The written scenario, re-simulated", "",
              "| run | " + " | ".join(objs) + " |", "|---|" + "---:|" * len(objs)]
    for n, m in res.verification["runs"].items():
        lines.append(f"| {n} | " + " | ".join(f"{m[o]:.4g}" for o in objs) + " |")
    lines += ["", f"Reproduces the chosen point: {res.verification['reproduced']} (max objective difference "
              f"{res.verification['max_abs_objective_difference']:.3g}).", ""]
    return "\n".join(lines)


def _manifest(res: OptimiseResult, files: list[str]) -> dict:
    st = res.study
    return {"command": "optimise", "study": st.spec.name, "study_file": st.source, "study_sha256": st.sha256, "seed": st.spec.seed,
            "workers": res.workers, "executor": res.executor, **manifest_base("pymoo"), "wall_time_s": round(res.wall_time, 3),
            "evaluation_wall_time_s": round(sum(e["wall_time"] for e in res.evaluations), 3),
            "files": files, "validated_study": st.spec.model_dump(mode="json")}


def write_optimise_outputs(res: OptimiseResult, out_dir: str | Path) -> list[Path]:
    """Write every output: all contents are built first, then the folder is put in place whole."""
    files = {"evaluations.csv": evaluations_csv(res),
             "pareto_front.csv": front_csv(res),
             "chosen_scenario.toml": res.scenario_text,
             "metrics.json": json_text(metrics_document(res), allow_nan=False),
             "report.md": report_markdown(res)}
    if res.study.spec.figures:
        files["pareto.png"] = pareto_figure(res)
    files["manifest.json"] = json_text(_manifest(res, list(files)))
    return write_folder(out_dir, files, "optimise")
