"""An identification study's outputs: models, metrics.json, report.md, the CSV tables, the figures, manifest.json."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...fileio import csv_text, json_safe, json_text, png_bytes, pyplot
from ...staging import write_folder
from ...scenario import scenario_hash
from ..common import manifest_base
from .config import INPUTS, OUTPUTS, UNITS, study_hash
from .data import Dataset, road_pairs
from .run import IdentifyResult, best_within, free_run

__all__ = ["metrics_document", "report_markdown", "curves_figure", "identification_figure",
           "write_identify_outputs", "COLOURS"]

def metrics_document(res: IdentifyResult) -> dict:
    """metrics.json: the model, the data, the training, the comparison and the held-out errors."""
    st = res.study
    return {
        "study": st.name,
        "model": {"sizes": [len(INPUTS), st.network.hidden, len(OUTPUTS)], "n_weights": res.models["bp"].n_weights,
                  "inputs": [f"{c}(k-1)" for c in INPUTS], "outputs": [f"{c}(k)" for c in OUTPUTS],
                  "hidden_activation": "bipolar_sigmoid", "output_activation": "linear",
                  "sample_time_s": st.data.sample_time, "in_range": res.data.in_norm.to_dict(),
                  "out_range": res.data.out_norm.to_dict()},
        "data": {"noise_std": {c: getattr(st.noise, c) for c in INPUTS}, "noise_seed": st.seed,
                 "train_pairs": int(res.data.X.shape[0]),
                 "roads": {r.name: {"scenario": rr.scenario, "overrides": rr.overrides, "samples": int(r.t.size),
                                    "train_pairs": r.n_train, "test_pairs": r.n_pairs - r.n_train,
                                    "test_only": r.test_only}
                           for r, rr in zip(res.data.roads, st.data.roads)}},
        "training": {"methods": st.training.methods, "seeds": st.training.seeds,
                     "evaluations": st.training.evaluations, "bp": st.bp.model_dump(), "pso": st.pso.model_dump(),
                     "pso_bp_split": st.training.pso_bp_split,
                     "wall_time_s": {m: [float(c.wall_time[-1]) for c in cs] for m, cs in res.curves.items()}},
        "comparison": res.comparison,
        "held_out": res.held_out,
        "wall_time_s": round(res.wall_time, 3),
    }


def report_markdown(res: IdentifyResult) -> str:
    """report.md: the verdicts and their tables."""
    st, cmp = res.study, res.comparison
    ms = list(res.curves)
    ee = cmp["equal_evaluations"]
    lines = [f"# {st.name}: PSO vs BP training of a 3-{st.network.hidden}-2 identification network",
             "", st.description, "",
             f"One-step-ahead NARX predictor, inputs z_r, body_acc, susp_defl at k-1, outputs body_acc, "
             f"susp_defl at k; {res.data.X.shape[0]} training pairs at {st.data.sample_time:g} s from "
             f"{', '.join(r.name for r in st.data.roads)}; noise std z_r {st.noise.z_r:g} m, body_acc "
             f"{st.noise.body_acc:g} m/s², susp_defl {st.noise.susp_defl:g} m; seeds {st.training.seeds}; "
             f"BP lr {st.bp.lr:g}, momentum {st.bp.momentum:g}; PSO {st.pso.n_particles} particles, "
             f"c1 {st.pso.c1:g}, c2 {st.pso.c2:g}, w {st.pso.w:g}, weights in ±{st.pso.bound:g}.", "",
             "## Verdict", "", f"- Equal loss evaluations: {ee['verdict']}",
             f"- Equal iterations: {cmp['equal_iterations']['verdict']}", f"- To target: {cmp['to_target']['verdict']}",
             "", "## Median best training loss at equal loss evaluations", "",
             "| evaluations | " + " | ".join(ms) + " | PSO lower than BP in |",
             "|---:|" + "---:|" * len(ms) + "---:|"]
    for i, b in enumerate(ee["budgets"]):
        lines.append(f"| {b} | " + " | ".join(f"{ee['median_loss'][m][i]:.4g}" for m in ms)
                     + f" | {ee['pso_lower_in_seeds'][i]} seeds |")
    ho = res.held_out
    lines += ["", f"Persistence baseline (ŷ_k = y_(k-1)): training loss {cmp['persistence_train_loss']:.4g}, "
              f"test loss {ho['test_loss']['persistence']['median']:.4g}; "
              "median test loss: " + ", ".join(f"{m} {ho['test_loss'][m]['median']:.4g}" for m in ms) + ".",
              "", f"## Held-out errors (first seed, {', '.join(OUTPUTS)}: NRMSE vs the noise-free signal)", "",
              "| road | model | one-step body_acc | one-step susp_defl | free-run body_acc | free-run susp_defl |",
              "|---|---|---:|---:|---:|---:|"]
    for rn, road in ho["roads"].items():
        p = road["persistence"]
        lines.append(f"| {rn} | persistence | {p['body_acc']['nrmse_vs_clean']:.3g} | "
                     f"{p['susp_defl']['nrmse_vs_clean']:.3g} | | |")
        for m in ms:
            o, f = road[m]["one_step"], road[m]["free_run"]
            lines.append(f"| {rn} | {m} | {o['body_acc']['nrmse_vs_clean']:.3g} | {o['susp_defl']['nrmse_vs_clean']:.3g}"
                         f" | {f['body_acc']['nrmse_vs_clean']:.3g} | {f['susp_defl']['nrmse_vs_clean']:.3g} |")
    lines += ["", "NRMSE = RMSE / standard deviation of the noise-free signal over the held-out part: 1 is no "
              "better than predicting its mean.  Free run: the network's own outputs fed back (parallel model) "
              "from the first held-out sample, the measured road kept.",
              "", "Wall times are measured on a shared machine: read the evaluation counts, not the seconds.", ""]
    return "\n".join(lines)


def _csv(header: list[str], rows) -> str:
    return csv_text(header, rows, ".12g")


def _curves_csv(curves: dict) -> str:
    rows = []
    for m, cs in curves.items():
        for c in cs:
            idx = np.unique(np.round(np.geomspace(1, c.loss.size, 300)).astype(int) - 1)
            rows += [(m, float(c.seed), float(c.iteration[j]), float(c.evaluations[j]), float(c.wall_time[j]),
                      float(c.loss[j])) for j in idx]
    return _csv(["method", "seed", "iteration", "evaluations", "wall_time_s", "best_loss"], rows)


def _dataset_csv(data: Dataset) -> str:
    rows = []
    for r in data.roads:
        for k in range(r.t.size):
            split = "train" if 1 <= k <= r.n_train else ("start" if k == 0 else "test")
            rows.append((r.name, r.t[k], split, *r.clean[k], *r.measured[k]))
    return _csv(["road", "t", "split", *INPUTS, *(f"{c}_measured" for c in INPUTS)], rows)


def _predictions(res: IdentifyResult) -> dict:
    out = {}
    for r in res.data.roads:
        X, Y = road_pairs(r)
        p = {"t": r.t[1:], "measured": Y, "clean": road_pairs(r, clean=True)[1]}
        for m, net in res.models.items():
            p[m] = net(X)
            fr = np.full_like(Y, np.nan)
            fr[r.n_train:] = free_run(net, r, r.n_train)
            p[m + "_free"] = fr
        out[r.name] = p
    return out


def _predictions_csv(res: IdentifyResult, preds: dict) -> str:
    ms = list(res.models)
    head = ["road", "t", "split"] + [f"{o}_measured" for o in OUTPUTS] + [f"{o}_clean" for o in OUTPUTS]
    for m in ms:
        head += [f"{o}_{m}" for o in OUTPUTS] + [f"{o}_{m}_free_run" for o in OUTPUTS]
    rows = []
    for r in res.data.roads:
        p = preds[r.name]
        for j in range(r.n_pairs):
            row = [r.name, p["t"][j], "train" if j < r.n_train else "test", *p["measured"][j], *p["clean"][j]]
            for m in ms:
                row += [*p[m][j], *p[m + "_free"][j]]
            rows.append(row)
    return _csv(head, rows)


COLOURS = {"bp": "tab:blue", "pso": "tab:red", "pso_bp": "tab:green"}


def curves_figure(res: IdentifyResult) -> bytes:
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    base = res.comparison["persistence_train_loss"]
    # pso_bp first: its PSO phase is the pso curve itself, which must stay visible on top.
    order = sorted(res.curves, key=lambda m: {"pso_bp": 0, "bp": 1, "pso": 2}[m])
    for ax, by, label in zip(axes, ("iteration", "evaluations", "wall_time"),
                             ("iterations (BP epochs / PSO swarm moves)", "loss evaluations over the training data",
                              "wall time [s]")):
        for m in order:
            cs = res.curves[m]
            style = "--" if m == "pso_bp" else "-"
            for i, c in enumerate(cs):
                x = getattr(c, by) + (1 if by == "iteration" else 0)
                ax.loglog(x, c.loss, color=COLOURS[m], alpha=0.35 if len(cs) > 1 else 1.0, linewidth=0.9,
                          linestyle=style, label=f"{m} ({len(cs)} seeds)" if i == 0 else None)
            if by != "wall_time" and len(cs) > 1:
                grid = np.unique(np.round(np.geomspace(1, cs[0].loss.size, 200)).astype(int) - 1)
                axis = getattr(cs[0], by)[grid]
                med = np.median([[best_within(c, a, by) for a in axis] for c in cs], axis=0)
                ax.loglog(axis + (1 if by == "iteration" else 0), med, color=COLOURS[m], linewidth=2.2,
                          linestyle=style)
        ax.axhline(base, color="k", linestyle=":", linewidth=1, label="persistence ŷ_k = y_(k-1)")
        ax.set_xlabel(label + (" + 1" if by == "iteration" else ""))
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("best training loss E (normalised)")
    axes[1].legend(fontsize=8)
    fig.suptitle(f"{res.study.name}: training curves (thick: median over seeds)", fontsize=10)
    fig.tight_layout()
    return png_bytes(fig)


def identification_figure(res: IdentifyResult, preds: dict, free: bool = False) -> bytes:
    """Seed Figs. 6-9: actual vs identified body acceleration and suspension deflection."""
    plt = pyplot()
    roads = res.data.roads
    fig, axes = plt.subplots(len(roads), 2, figsize=(13, 3.6 * len(roads)), squeeze=False)
    for row, r in zip(axes, roads):
        p = preds[r.name]
        t_split = p["t"][r.n_train] if r.n_train < r.n_pairs else None
        for o, ax in enumerate(row):
            ax.plot(p["t"], p["measured"][:, o], color="0.55", linewidth=1.6, label="actual (measured)")
            for m in res.models:
                ax.plot(p["t"], p[m + ("_free" if free else "")][:, o], color=COLOURS[m], linewidth=0.9,
                        linestyle="--" if m == "pso" else "-", label=f"identified, {m}")
            if t_split is not None:
                ax.axvspan(t_split, p["t"][-1], color="0.9", zorder=0, label="held out")
                if free:
                    ax.set_xlim(t_split, p["t"][-1])
            ax.set_ylabel(f"{OUTPUTS[o]} [{UNITS[OUTPUTS[o]]}]")
            ax.set_title(f"{r.name}: {'sprung mass acceleration' if o == 0 else 'suspension deflection'}", fontsize=9)
            ax.grid(True, alpha=0.3)
        row[0].legend(fontsize=7, loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    mode = "free run (outputs fed back) on the held-out part" if free else "one-step-ahead prediction"
    fig.suptitle(f"{res.study.name}: actual vs identified, {mode} (seed {res.study.training.seeds[0]})", fontsize=10)
    fig.tight_layout()
    return png_bytes(fig)


def _manifest(res: IdentifyResult, files: list[str]) -> dict:
    st = res.study
    return {"command": "identify", "study": st.name, "study_file": st.source, "study_sha256": study_hash(st), "seed": st.seed,
            "training_seeds": st.training.seeds, **manifest_base(), "wall_time_s": round(res.wall_time, 3),
            "scenarios": {r.name: {"file": r.scenario, "sha256": scenario_hash(s)}
                          for r, s in zip(st.data.roads, st.scenarios)},
            "files": files, "validated_study": st.model_dump(mode="json")}


def write_identify_outputs(res: IdentifyResult, out_dir: str | Path) -> list[Path]:
    """Write every output: all contents are built first, then the folder is put in place whole."""
    st = res.study
    preds = _predictions(res)
    files = {"metrics.json": json_text(json_safe(metrics_document(res)), allow_nan=False),
             "report.md": report_markdown(res),
             "training_curves.csv": _curves_csv(res.curves),
             "dataset.csv": _dataset_csv(res.data),
             "predictions.csv": _predictions_csv(res, preds)}
    if st.output.figures:
        files["training_curves.png"] = curves_figure(res)
        files["identification.png"] = identification_figure(res, preds)
        files["identification_free_run.png"] = identification_figure(res, preds, free=True)
    models = {f"model_{m}.json": net.to_json(meta={
        "study": st.name, "method": m, "seed": st.training.seeds[0], "study_sha256": study_hash(st),
        "inputs": [f"{c}(k-1)" for c in INPUTS], "outputs": [f"{c}(k)" for c in OUTPUTS],
        "sample_time_s": st.data.sample_time, "train_loss": float(res.curves[m][0].loss[-1]),
        "command": " ".join(["afc-mujoco", "identify", st.source])}) for m, net in res.models.items()}
    files["manifest.json"] = json_text(_manifest(res, list(models) + list(files)))
    return write_folder(out_dir, {**models, **files}, "identify")
