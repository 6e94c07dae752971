"""A league's files: league.csv, league.png, report.md, tuned/<scheme>.toml, manifest.json.

Every file but manifest.json depends only on the suite (never on the executor or timing), so
the same suite and seed give the same bytes whatever runs the cases.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...fileio import csv_text, json_text, png_bytes, pyplot
from ...staging import write_folder
from ...tomlio import toml_document
from ...metrics import CHANGE_CONVENTION, change_column
from ..common import manifest_base
from ..optimise.run import _absolute_paths
from .config import NOMINAL, is_afc
from .run import PITCH_METRICS, LeagueResult, score

__all__ = ["CSV_METRICS", "csv_metrics", "reduction_metrics", "league_rows", "league_csv", "standings",
           "report_markdown",
           "league_figure", "tuned_scenarios", "write_league_outputs"]

#: Metrics written per row of league.csv.
CSV_METRICS = ("body_acc_rms", "body_disp_rms", "body_acc_peak", "body_disp_peak", "body_acc_wk_rms",
               "susp_defl_peak", "tyre_defl_rms", "dynamic_tyre_load_ratio", "f_act_rms", "f_act_peak",
               "f_cmd_peak", "lift_off_time")


def csv_metrics(res: LeagueResult) -> tuple[str, ...]:
    """The metrics of each league.csv row: :data:`CSV_METRICS`, and on a half car its pitch too."""
    half = res.league.spec.base.get("rig", {}).get("kind") == "half_car"
    return CSV_METRICS + (PITCH_METRICS if half else ())


def reduction_metrics(res: LeagueResult) -> list[str]:
    """The metrics whose changes vs passive and vs the baseline are reported: the claim's, then the
    objective's."""
    spec = res.league.spec
    return list(dict.fromkeys(list(spec.claim.metrics) + list(spec.tuning.objective)))


def _red(x: float | None, base: float | None) -> float | None:
    """Change of x against base [%] (metrics.CHANGE_CONVENTION: negative = x is smaller = better);
    None when undefined."""
    if x is None or base is None or not (base > 0) or not math.isfinite(x):
        return None
    return 100.0 * (x / base - 1.0)


def _baseline_pool(res: LeagueResult) -> list[str]:
    """Schemes that may be "the best tuned non-AFC baseline": tuned, feasible, no AFC loop."""
    return [s.name for s in res.league.spec.schemes
            if s.tune and s.kind != "passive" and not is_afc(s.kind) and res.feasible(s.name)]


def league_rows(res: LeagueResult) -> list[dict]:
    """One row per scheme x test road x plant (suite order), with its changes vs passive and vs the
    best baseline (``<metric>_change_vs_passive_pct``, ``..._vs_baseline_pct``; negative = better)."""
    lg, spec = res.league, res.league.spec
    w = spec.tuning.objective
    red = reduction_metrics(res)
    pool = _baseline_pool(res)
    rows = []
    for s in spec.schemes:
        for p in lg.plant_overrides:
            for r in spec.test:
                case = res.test[(s.name, r.name, p)]
                passive = res.test[(lg.passive.name, r.name, p)]
                ok = case["status"] == "ok" and passive["status"] == "ok"
                m = case["metrics"] if case["status"] == "ok" else None
                pm = passive["metrics"] if passive["status"] == "ok" else None
                scores = {b: score(res.test[(b, r.name, p)]["metrics"], pm, w) for b in pool
                          if pm is not None and res.test[(b, r.name, p)]["status"] == "ok"}
                best = min(scores, key=lambda b: (scores[b], pool.index(b))) if scores else None
                bm = res.test[(best, r.name, p)]["metrics"] if best else None
                row = {"scheme": s.name, "controller": s.kind, "afc": is_afc(s.kind), "tuned": bool(s.tune),
                       "feasible": res.feasible(s.name), "road": r.name, "plant": p, "status": case["status"]}
                row.update({k: (m.get(k) if m else None) for k in csv_metrics(res)})
                row["score"] = score(m, pm, w) if ok else None
                row.update({change_column(k, "passive"): _red(m[k], pm[k]) if ok else None for k in red})
                row["best_baseline"] = best or ""
                row.update({change_column(k, "baseline"): _red(m[k], bm[k]) if ok and bm else None for k in red})
                row["limits_met"] = (all(m[k] <= lim for k, lim in spec.limits.items()) if m else None)
                row["error"] = case["message"]
                rows.append(row)
    return rows


def league_csv(rows: list[dict]) -> str:
    header = list(rows[0])
    return csv_text(header, [[row[h] for h in header] for row in rows])


def _stats(values) -> tuple[float | None, float | None, float | None]:
    """Mean, worst (largest) and least of the defined values (None when there are none)."""
    v = [x for x in values if x is not None]
    return (float(np.mean(v)), max(v), min(v)) if v else (None, None, None)


def standings(res: LeagueResult, rows: list[dict]) -> list[dict]:
    """Per scheme, on the nominal plant: mean and worst of the score, each metric and each
    change (negative = better) over the test roads; the rank among feasible schemes (by mean score)."""
    red = reduction_metrics(res)
    out = []
    for s in res.league.spec.schemes:
        mine = [r for r in rows if r["scheme"] == s.name and r["plant"] == NOMINAL]
        st = {"scheme": s.name, "kind": s.kind, "tuned": bool(s.tune), "feasible": res.feasible(s.name),
              "failed_roads": sum(r["status"] != "ok" for r in mine),
              "test_limit_misses": sum(r["limits_met"] is False for r in mine)}
        st["score_mean"], st["score_worst"], _ = _stats(r["score"] for r in mine)
        for k in csv_metrics(res):
            st[f"{k}_mean"], st[f"{k}_worst"], _ = _stats(r[k] for r in mine)
        for k in red:
            for vs in ("passive", "baseline"):
                mean, most, _ = _stats(r[change_column(k, vs)] for r in mine)
                st[f"{k}_{vs}_mean"], st[f"{k}_{vs}_worst"] = mean, most   # the worst change is the largest
        out.append(st)
    ranked = sorted((st for st in out if st["feasible"] and st["kind"] != "passive" and st["score_mean"] is not None
                     and not st["failed_roads"]), key=lambda st: st["score_mean"])
    for i, st in enumerate(ranked):
        st["rank"] = i + 1
    return out


def _f(x, fmt=".3g") -> str:
    return "—" if x is None else format(x, fmt)


def _pct(x) -> str:
    return "—" if x is None else f"{x:+.1f} %"


def _degradation(res: LeagueResult, rows: list[dict]) -> dict[str, dict[str, float | None]]:
    """Per scheme and plant change: the mean change of the score over the test roads [%]."""
    out = {}
    for s in res.league.spec.schemes:
        nom = {r["road"]: r["score"] for r in rows if r["scheme"] == s.name and r["plant"] == NOMINAL}
        out[s.name] = {}
        for p in list(res.league.plant_overrides)[1:]:
            ch = [100.0 * (r["score"] / nom[r["road"]] - 1.0) for r in rows
                  if r["scheme"] == s.name and r["plant"] == p and r["score"] is not None and nom.get(r["road"])]
            out[s.name][p] = float(np.mean(ch)) if ch else None
    return out


def report_markdown(res: LeagueResult, rows: list[dict], table: list[dict]) -> str:
    lg, spec = res.league, res.league.spec
    t, red = spec.tuning, reduction_metrics(res)
    obj = " + ".join(f"{w:g}·{k}/passive" for k, w in t.objective.items())
    lines = [f"# League {spec.name}", "", spec.description, "",
             f"Every tuned scheme: pymoo {t.method.upper()}, population {t.population} × "
             f"{t.generations + 1} generations = **{t.budget} evaluations**, seed {spec.seed}; objective "
             f"mean over the training roads of ({obj}) / {sum(t.objective.values()):g} (score 1 = passive, "
             "lower is better); limits on every training road: "
             + (", ".join(f"{k} ≤ {v:g}" for k, v in spec.limits.items()) or "none") + ".", "",
             f"Training roads (the only roads the optimiser saw): {', '.join(r.name for r in spec.train)}. "
             f"Test roads: {', '.join(r.name for r in spec.test)}. Plants: "
             + ", ".join(f"{p} ({'; '.join(o) or 'as designed'})" for p, o in lg.plant_overrides.items()) + ".", ""]
    ranked = sorted((st for st in table if "rank" in st), key=lambda st: st["rank"])
    others = [st for st in table if "rank" not in st]
    lines += ["## League (nominal plant, test roads)", "",
              "Mean and worst over the test roads. Changes are of " + ", ".join(red)
              + " against passive and against the best tuned non-AFC baseline of each road "
              "(the feasible tuned non-AFC scheme of least score there; a baseline against itself is 0 %): "
              + CHANGE_CONVENTION + ".", "",
              "| rank | scheme | score mean | score worst | "
              + " | ".join(f"{k} vs passive mean / worst | {k} vs baseline mean / worst" for k in red)
              + " | test-road limit misses |",
              "|---:|---|---:|---:|" + "---:|---:|" * len(red) + "---:|"]
    for st in ranked + others:
        rank = st.get("rank") or ("reference" if st["kind"] == "passive" else
                                  "infeasible" if not st["feasible"] else "failed")
        lines.append(f"| {rank} | {st['scheme']} | {_f(st['score_mean'])} | {_f(st['score_worst'])} | "
                     + " | ".join(f"{_pct(st[f'{k}_passive_mean'])} / {_pct(st[f'{k}_passive_worst'])} | "
                                  f"{_pct(st[f'{k}_baseline_mean'])} / {_pct(st[f'{k}_baseline_worst'])}" for k in red)
                     + f" | {st['test_limit_misses']} |")
    shown = [k for k in csv_metrics(res) if k != "lift_off_time"]
    lines += ["", "### Metrics (mean / worst over the test roads, nominal plant)", "",
              "| scheme | " + " | ".join(shown) + " |", "|---|" + "---:|" * len(shown)]
    for st in table:
        lines.append(f"| {st['scheme']} | " + " | ".join(f"{_f(st[f'{k}_mean'])} / {_f(st[f'{k}_worst'])}"
                                                          for k in shown) + " |")
    infeasible = [st for st in table if not st["feasible"]]
    lines += ["", "## Feasibility on the training roads", ""]
    if not infeasible:
        lines.append("Every scheme meets every limit on the training roads with its chosen gains.")
    for st in infeasible:
        c = res.train_check[st["scheme"]]
        why = c["message"] or ", ".join(f"{k} over by {100 * v:.1f} %" for k, v in c["constraints"].items() if v > 0)
        lines.append(f"- **{st['scheme']}: infeasible, not ranked** — {why}.")
    deg = _degradation(res, rows)
    plants = list(lg.plant_overrides)[1:]
    if plants:
        lines += ["", "## Plant changes the designs did not know", "",
                  "Mean change of the score over the test roads against the nominal plant (positive: worse); "
                  "the score is against the passive rig of the same changed plant.", "",
                  "| scheme | " + " | ".join(plants) + " |", "|---|" + "---:|" * len(plants)]
        for s in spec.schemes:
            lines.append(f"| {s.name} | " + " | ".join(_pct(deg[s.name][p]) for p in plants) + " |")
    lines += ["", "## The claim beside the measurement", "",
              f"Claimed ({spec.claim.source}): a reduction of ≥ {spec.claim.vs_passive:g} % vs passive and ≥ "
              f"{spec.claim.vs_baseline:g} % vs the baseline, on " + ", ".join(spec.claim.metrics)
              + f", i.e. a change ≤ {-spec.claim.vs_passive:+g} % and ≤ {-spec.claim.vs_baseline:+g} % "
              "(negative = better).", ""]
    afc = [st for st in table if is_afc(st["kind"])]
    for st in afc:
        if not st["feasible"]:
            lines.append(f"- {st['scheme']}: infeasible under the limits; no claim can be judged.")
            continue
        parts, met = [], True
        for k in spec.claim.metrics:
            p, b = st.get(f"{k}_passive_mean"), st.get(f"{k}_baseline_mean")
            pw, bw = st.get(f"{k}_passive_worst"), st.get(f"{k}_baseline_worst")
            met &= p is not None and b is not None and p <= -spec.claim.vs_passive and b <= -spec.claim.vs_baseline
            parts.append(f"{k} {_pct(p)} vs passive (worst road {_pct(pw)}), {_pct(b)} vs the best tuned "
                         f"baseline (worst road {_pct(bw)})")
        lines.append(f"- {st['scheme']}: " + "; ".join(parts) + (" — the claim holds on the mean." if met
                                                                   else " — **the claim does not hold**."))
    if not afc:
        lines.append("No AFC scheme in this league.")
    lines += ["", "## Tuning", "", "| scheme | evaluations | training score | reproduced | gains |",
              "|---|---:|---:|---|---|"]
    for s in spec.schemes:
        tu, c = res.tuning[s.name], res.train_check[s.name]
        if tu.best is None:
            lines.append(f"| {s.name} | 0 (as given) | {_f(c['objective'], '.4g')} | — | — |")
            continue
        e = tu.evaluations[tu.best]
        lines.append(f"| {s.name} | {len(tu.evaluations)} | {_f(e['objective'], '.4g')} | "
                     f"{c['objective'] == e['objective']} | "
                     + ", ".join(f"{k} = {v:.5g}" for k, v in tu.gains.items()) + " |")
    return "\n".join(lines) + "\n"


def league_figure(res: LeagueResult, table: list[dict], rows: list[dict]) -> bytes:
    """Left: mean change vs passive per scheme (negative = better; ranked; infeasible grey); right:
    degradation."""
    plt = pyplot()
    red = reduction_metrics(res)[:2]
    order = sorted((st for st in table if st["kind"] != "passive"),
                   key=lambda st: (st.get("rank") is None, st.get("rank") or 0, st["scheme"]))
    plants = list(res.league.plant_overrides)[1:]
    fig, axes = plt.subplots(1, 2 if plants else 1, figsize=(12 if plants else 7, 0.5 * len(order) + 2.2),
                             squeeze=False)
    ax = axes[0, 0]
    y = np.arange(len(order))
    h = 0.8 / len(red)
    from ...palette import mpl_colours
    scheme_colour = mpl_colours(st["scheme"] for st in order)   # each scheme's colour in every figure
    hatches = ("", "///", "xx", "..")
    for j, k in enumerate(red):
        vals = [st[f"{k}_passive_mean"] or 0.0 for st in order]
        colors = [scheme_colour[st["scheme"]] if st.get("rank") else "0.75" for st in order]
        # The metric by hatching (the colour is the scheme's); the legend's patch is neutral.
        ax.barh(y + (j - (len(red) - 1) / 2) * h, vals, h, color=colors, hatch=hatches[j % len(hatches)],
                edgecolor="0.2", linewidth=0.5)
    ax.set_yticks(y, [(f"{st['rank']}. " if st.get("rank") else "") + st["scheme"]
                      + ("" if st["feasible"] else " (infeasible)") for st in order])
    ax.invert_yaxis()
    claim = ax.axvline(-res.league.spec.claim.vs_passive, color="k", ls="--", lw=1, label="claim vs passive")
    ax.set_xlabel("mean change vs passive over the test roads [%] (negative = better)")
    from matplotlib.patches import Patch
    keys = [Patch(facecolor="white", edgecolor="0.2", hatch=hatches[j % len(hatches)], label=k)
            for j, k in enumerate(red)]
    ax.legend(handles=keys + [claim], loc="best", fontsize=8)   # the bars grow leftwards from 0
    ax.set_title(f"{res.league.spec.name}: {res.league.spec.tuning.budget} evaluations per scheme")
    if plants:
        deg = _degradation(res, rows)
        grid = np.array([[np.nan if deg[st["scheme"]][p] is None else deg[st["scheme"]][p] for p in plants]
                         for st in order])
        ax2 = axes[0, 1]
        # Colours saturate at +-100 % so an outlier (a loop near instability) leaves the rest readable.
        lim = min(100.0, max(1.0, float(np.nanmax(np.abs(grid))) if np.isfinite(grid).any() else 1.0))
        im = ax2.imshow(grid, cmap="RdYlGn_r", vmin=-lim, vmax=lim, aspect="auto")
        for i in range(grid.shape[0]):
            for j in range(grid.shape[1]):
                if np.isfinite(grid[i, j]):
                    ax2.text(j, i, f"{grid[i, j]:+.0f}", ha="center", va="center", fontsize=8)
        ax2.set_xticks(range(len(plants)), plants, rotation=20, ha="right", fontsize=8)
        ax2.set_yticks(range(len(order)), [st["scheme"] for st in order])
        ax2.set_title("score change under plant changes [%] (+: worse)")
        fig.colorbar(im, ax=ax2, shrink=0.8)
    fig.tight_layout()
    return png_bytes(fig)


def tuned_scenarios(res: LeagueResult, command: str) -> dict[str, str]:
    """Per non-passive scheme, a runnable scenario: passive and the scheme with its chosen gains
    on the first test road."""
    lg, spec = res.league, res.league.spec
    road = spec.test[0]
    out = {}
    for s in spec.schemes:
        if s.kind == "passive":
            continue
        tu = res.tuning[s.name]
        raw = _absolute_paths(lg.raw(s, road, x=tu.x), Path(lg.base_dir))
        raw["controllers"] = [{"kind": "passive"}] + raw["controllers"]
        raw["name"] = f"{spec.name}_{s.name}"
        gains = ", ".join(f"{k} = {v!r}" for k, v in tu.gains.items()) or "none tuned (as given)"
        raw["description"] = f"{s.name} with the gains of league {spec.name} on {road.name}"
        header = (f"Written by `{command}`: scheme {s.name!r} ({s.kind}), gains chosen by pymoo "
                  f"{spec.tuning.method.upper()} ({spec.tuning.budget} evaluations, seed {spec.seed}) on the "
                  f"training roads {', '.join(r.name for r in spec.train)}.\nGains: {gains}\n"
                  + ("" if res.feasible(s.name) else "INFEASIBLE: these gains break the league's limits.\n")
                  + "Other roads: --set road.<key>=...; the league's limits are not checked by `run`.")
        out[f"{s.name}.toml"] = toml_document(raw, header)
    return out


def write_league_outputs(res: LeagueResult, out_dir: str | Path, command: str = "afc-mujoco league") -> list[Path]:
    """Every file (tuned/ in its own sub-folder): contents built first, then the folder put in place
    whole (:func:`afc_mujoco.staging.write_folder`)."""
    rows = league_rows(res)
    table = standings(res, rows)
    files = {"league.csv": league_csv(rows), "report.md": report_markdown(res, rows, table)}
    if res.league.spec.figures:
        files["league.png"] = league_figure(res, table, rows)
    tuned = tuned_scenarios(res, command)
    lg = res.league
    manifest = {"command": "league", "suite": lg.spec.name, "suite_file": lg.source, "suite_sha256": lg.sha256, "seed": lg.spec.seed,
                "executor": res.executor, "budget_per_scheme": lg.spec.tuning.budget,
                "evaluations": {n: len(t.evaluations) for n, t in res.tuning.items()},
                "tuning_roads": res.tuning_roads, **manifest_base("pymoo"),
                "wall_time_s": round(res.wall_time, 3), **{k: round(v, 3) for k, v in res.times.items()},
                "files": list(files) + [f"tuned/{n}" for n in tuned],
                "validated_suite": lg.spec.model_dump(mode="json")}
    # The compiled rig values (SI, afc_mujoco.build.rig_params) of the nominal plant (``rig``) and of
    # each plant change (``plant_rigs``): what each ran.
    from ...build import rig_params_of_raw, rig_record
    rigs = {p: rig_params_of_raw(lg.raw(lg.passive, lg.spec.train[0], p), lg.base_dir) for p in lg.plant_overrides}
    nominal = rigs.pop(next(iter(lg.plant_overrides)))
    manifest.update(**rig_record(nominal), plant_rigs=rigs)
    files["manifest.json"] = json_text(manifest)
    return write_folder(out_dir, {**files, **{f"tuned/{n}": text for n, text in tuned.items()}}, "league")
