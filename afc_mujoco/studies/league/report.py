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
from .config import MODEL_SUFFIX, NOMINAL, is_afc
from .run import PITCH_METRICS, LeagueResult, score
from .stats import BOUND_MARGIN, CONVERGED, LEVEL, at_bounds, bootstrap, charged, convergence, limit_excess

__all__ = ["CSV_METRICS", "csv_metrics", "reduction_metrics", "design_of", "league_rows", "league_csv", "standings",
           "tuning_summary", "report_markdown", "league_figure", "convergence_figure", "tuned_scenarios",
           "write_league_outputs"]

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


def design_of(res: LeagueResult, name: str) -> str:
    """How a scheme's gains were found: "tuned" (on the rig), "model" (on the linear model only)
    or "given" (as the suite gives them)."""
    if name.endswith(MODEL_SUFFIX) and name[:-len(MODEL_SUFFIX)] in res.model_designs:
        return "model"
    return "tuned" if res.tuning[name][0].tuned else "given"


def _baseline_pool(res: LeagueResult, seed: int) -> list[str]:
    """Schemes that may be "the best non-AFC baseline" of a road under one seed: tuned on the rig
    or designed on the model, no AFC loop, feasible with that seed's design."""
    return [s.name for s in res.schemes
            if s.kind != "passive" and not is_afc(s.kind) and design_of(res, s.name) != "given"
            and res.feasible(s.name, seed)]


def league_rows(res: LeagueResult) -> list[dict]:
    """One row per scheme x seed x plant x test road (the schemes in :attr:`LeagueResult.schemes`
    order), with the score, the limits' excess and the score charged with it (:mod:`.stats`), and
    the changes vs passive and vs the best baseline of the same road, plant and seed
    (``<metric>_change_vs_passive_pct``, ``..._vs_baseline_pct``; negative = better)."""
    lg, spec = res.league, res.league.spec
    w = spec.tuning.objective
    red = reduction_metrics(res)
    rows = []

    def charged_score(m, pm):
        return charged(score(m, pm, w), limit_excess(m, spec.limits))

    for s in res.schemes:
        for seed in res.seeds:
            pool = _baseline_pool(res, seed)
            for p in lg.plant_overrides:
                for r in spec.test:
                    case = res.test[(s.name, r.name, p, seed)]
                    passive = res.test[(lg.passive.name, r.name, p, seed)]
                    ok = case["status"] == "ok" and passive["status"] == "ok"
                    m = case["metrics"] if case["status"] == "ok" else None
                    pm = passive["metrics"] if passive["status"] == "ok" else None
                    scores = {b: charged_score(res.test[(b, r.name, p, seed)]["metrics"], pm) for b in pool
                              if pm is not None and res.test[(b, r.name, p, seed)]["status"] == "ok"}
                    best = min(scores, key=lambda b: (scores[b], pool.index(b))) if scores else None
                    bm = res.test[(best, r.name, p, seed)]["metrics"] if best else None
                    row = {"scheme": s.name, "controller": s.kind, "afc": is_afc(s.kind), "tuned": bool(s.tune),
                           "design": design_of(res, s.name), "seed": seed, "feasible": res.feasible(s.name, seed),
                           "road": r.name, "plant": p, "status": case["status"]}
                    row.update({k: (m.get(k) if m else None) for k in csv_metrics(res)})
                    row["score"] = score(m, pm, w) if ok else None
                    row["limit_excess"] = limit_excess(m, spec.limits) if m else None
                    row["score_charged"] = charged(row["score"], row["limit_excess"]) if ok else None
                    row.update({change_column(k, "passive"): _red(m[k], pm[k]) if ok else None for k in red})
                    row["best_baseline"] = best or ""
                    row.update({change_column(k, "baseline"): _red(m[k], bm[k]) if ok and bm else None
                                for k in red})
                    row["limits_met"] = (all(m[k] <= lim for k, lim in spec.limits.items()) if m else None)
                    row["error"] = case["message"]
                    rows.append(row)
    return rows


def league_csv(rows: list[dict]) -> str:
    header = list(rows[0])
    return csv_text(header, [[row[h] for h in header] for row in rows])


def _grid(mine: list[dict], roads: list[str], seeds: list[int], col: str) -> np.ndarray | None:
    """The [road, seed] array of one column of a scheme's nominal rows (None when a value is undefined)."""
    at = {(r["road"], r["seed"]): r[col] for r in mine}
    vals = [[at.get((road, seed)) for seed in seeds] for road in roads]
    if any(v is None or not math.isfinite(v) for row in vals for v in row):
        return None
    return np.array(vals, dtype=float)


def _over(mine: list[dict], seeds: list[int], col: str) -> tuple[float | None, float | None]:
    """(median over the seeds of the mean over the roads, the largest value of any road and seed)."""
    per_seed = []
    for seed in seeds:
        v = [r[col] for r in mine if r["seed"] == seed and r[col] is not None]
        if v:
            per_seed.append(float(np.mean(v)))
    every = [r[col] for r in mine if r[col] is not None]
    return (float(np.median(per_seed)) if per_seed else None), (max(every) if every else None)


def standings(res: LeagueResult, rows: list[dict]) -> list[dict]:
    """Per scheme, on the nominal plant: the score (median over the seeds of the mean charged score
    over the test roads), its worst seed and worst road with its interval; each metric and each change
    (negative = better) the same way; the test roads whose limits a design broke; the rank among
    ranked schemes (feasible on most seeds, no failed road) by score, and each ranked scheme's
    difference from the one ranked above it with its interval (tied: the interval holds 0)."""
    red = reduction_metrics(res)
    seeds, roads = res.seeds, [r.name for r in res.league.spec.test]
    rng = np.random.default_rng(res.league.spec.seed)
    out = []
    for s in res.schemes:
        mine = [r for r in rows if r["scheme"] == s.name and r["plant"] == NOMINAL]
        st = {"scheme": s.name, "kind": s.kind, "tuned": bool(s.tune), "design": design_of(res, s.name),
              "feasible": res.feasible(s.name), "feasible_seeds": res.feasible_seeds(s.name), "seeds": len(seeds),
              "failed_roads": len({r["road"] for r in mine if r["status"] != "ok"}),
              "test_limit_roads": sorted({r["road"] for r in mine if r["limits_met"] is False},
                                         key=roads.index),
              "test_limit_rows": sum(r["limits_met"] is False for r in mine)}
        per_seed = {seed: [r["score_charged"] for r in mine if r["seed"] == seed] for seed in seeds}
        seed_scores = {seed: float(np.mean(v)) for seed, v in per_seed.items() if v and None not in v}
        st["seed_scores"] = seed_scores
        st["score"], st["score_worst_road"] = _over(mine, seeds, "score_charged")
        st["score_worst_seed"] = max(seed_scores.values()) if seed_scores else None
        if seed_scores:
            order = sorted(seed_scores, key=lambda k: (seed_scores[k], k))
            st["median_seed"] = order[(len(order) - 1) // 2]
        else:
            st["median_seed"] = seeds[0]
        grid = _grid(mine, roads, seeds, "score_charged")
        st["score_ci"] = bootstrap(grid, None, rng)[1:] if grid is not None else None
        for k in csv_metrics(res):
            st[f"{k}_mean"], st[f"{k}_worst"] = _over(mine, seeds, k)
        for k in red:
            for vs in ("passive", "baseline"):
                col = change_column(k, vs)
                st[f"{k}_{vs}_mean"], st[f"{k}_{vs}_worst"] = _over(mine, seeds, col)
                g = _grid(mine, roads, seeds, col)
                st[f"{k}_{vs}_ci"] = bootstrap(g, None, rng)[1:] if g is not None else None
        st["_grid"] = grid
        out.append(st)
    ranked = sorted((st for st in out if st["feasible"] and st["kind"] != "passive" and st["score"] is not None
                     and not st["failed_roads"] and st["_grid"] is not None),
                    key=lambda st: (st["score"], st["scheme"]))
    for i, st in enumerate(ranked):
        st["rank"] = i + 1
        if i:
            d, lo, hi = bootstrap(st["_grid"], ranked[i - 1]["_grid"], rng)
            st["vs_above"] = (d, lo, hi)
            st["tied_with_above"] = lo <= 0.0 <= hi
    for st in out:
        del st["_grid"]
    return out


def _f(x, fmt=".3g") -> str:
    return "—" if x is None else format(x, fmt)


def _pct(x) -> str:
    return "—" if x is None else f"{x:+.1f} %"


def _ci(ci, pct: bool = True) -> str:
    if ci is None:
        return ""
    fmt = (lambda x: f"{x:+.1f}") if pct else (lambda x: f"{x:.3g}")
    return f" [{fmt(ci[0])}, {fmt(ci[1])}]"


def _degradation(res: LeagueResult, rows: list[dict]) -> dict[str, dict[str, float | None]]:
    """Per scheme and plant change: the mean change of the (charged) score over the test roads and
    seeds against the nominal plant [%]."""
    out = {}
    for s in res.schemes:
        nom = {(r["road"], r["seed"]): r["score_charged"] for r in rows
               if r["scheme"] == s.name and r["plant"] == NOMINAL}
        out[s.name] = {}
        for p in list(res.league.plant_overrides)[1:]:
            ch = [100.0 * (r["score_charged"] / nom[(r["road"], r["seed"])] - 1.0) for r in rows
                  if r["scheme"] == s.name and r["plant"] == p and r["score_charged"] is not None
                  and nom.get((r["road"], r["seed"]))]
            out[s.name][p] = float(np.mean(ch)) if ch else None
    return out


def _label(st: dict) -> str:
    if st["kind"] == "passive":
        return ""
    return {"model": " (model only)", "given": " (as given)"}.get(st["design"], "")


def tuning_summary(res: LeagueResult) -> dict[str, dict]:
    """Per tuned scheme: :func:`.stats.convergence` of its seeds, and the gains at a bound per seed."""
    out = {}
    for s in res.schemes:
        tus = res.tuning[s.name]
        if not tus[0].tuned:
            continue
        c = convergence([tu.best_so_far() for tu in tus])
        c["at_bounds"] = {tu.seed: hits for tu in tus if (hits := at_bounds(s, tu.x))}
        out[s.name] = c
    return out


def _claim_lines(res: LeagueResult, table: list[dict]) -> list[str]:
    spec = res.league.spec
    c = spec.claim
    lines = ["", "## The claim beside the measurement", "",
             f"Claimed ({c.source}): a reduction of ≥ {c.vs_passive:g} % vs passive and ≥ {c.vs_baseline:g} % vs "
             "the baseline, on " + ", ".join(c.metrics) + f", i.e. a change ≤ {-c.vs_passive:+g} % and ≤ "
             f"{-c.vs_baseline:+g} % (negative = better). Measured: the median over the seeds of the mean over the "
             f"test roads (nominal plant), with its {100 * LEVEL:g} % bootstrap interval over roads and seeds; the "
             "baseline is the best non-AFC baseline of each road and seed. The claim holds only where both "
             "intervals lie within it and the scheme broke no limit on a test road.", ""]
    afc = [st for st in table if is_afc(st["kind"])]
    for st in afc:
        if not st["feasible"]:
            lines.append(f"- {st['scheme']}: infeasible under the limits on {st['seeds'] - st['feasible_seeds']} of "
                         f"{st['seeds']} seeds; no claim can be judged.")
            continue
        parts, median_met, interval_met = [], True, True
        for k in c.metrics:
            p, b = st.get(f"{k}_passive_mean"), st.get(f"{k}_baseline_mean")
            pci, bci = st.get(f"{k}_passive_ci"), st.get(f"{k}_baseline_ci")
            median_met &= p is not None and b is not None and p <= -c.vs_passive and b <= -c.vs_baseline
            interval_met &= pci is not None and bci is not None and pci[1] <= -c.vs_passive \
                and bci[1] <= -c.vs_baseline
            parts.append(f"{k} {_pct(p)}{_ci(pci)} vs passive, {_pct(b)}{_ci(bci)} vs the best baseline")
        broke = st["test_limit_roads"]
        if broke:
            verdict = (f" — **not granted: it broke a limit on {len(broke)} test road(s)** "
                       f"({', '.join(broke)})")
        elif median_met and interval_met:
            verdict = " — the claim holds, within its interval."
        elif median_met:
            verdict = " — the claim holds on the median but **not across its interval**."
        else:
            verdict = " — **the claim does not hold**."
        lines.append(f"- {st['scheme']}: " + "; ".join(parts) + verdict)
    if not afc:
        lines.append("No AFC scheme in this league.")
    return lines


def _tuning_lines(res: LeagueResult, table: list[dict]) -> list[str]:
    spec = res.league.spec
    by = {st["scheme"]: st for st in table}
    summ = tuning_summary(res)
    lines = ["", "## Tuning", "",
             f"Each tuned scheme was tuned {len(res.seeds)} time(s), optimiser seeds "
             f"{', '.join(map(str, res.seeds))}, each with the whole budget. Training score: the chosen point's "
             "(each seed). Converged: in every seed, the best training score moved by less than "
             f"{100 * CONVERGED:g} % over the last quarter of the evaluations (convergence.png). A gain within "
             f"{100 * BOUND_MARGIN:g} % of its search interval of a bound is listed: the bound may bind. The gains "
             "shown are the median seed's (its tuned/<scheme>.toml).", "",
             "| scheme | evaluations per seed | training score per seed | converged | seeds' spread | gains "
             "(median seed) | at a bound |", "|---|---:|---|---|---:|---|---|"]
    for s in res.schemes:
        tus, st = res.tuning[s.name], by[s.name]
        checks = [res.train_check[(s.name, k)]["objective"] for k in res.seeds]
        if not tus[0].tuned:
            lines.append(f"| {s.name}{_label(st)} | 0 | {_f(checks[0], '.4g')} | — | — | "
                         + (", ".join(f"{k} = {v:.5g}" for k, v in res.model_designs[s.name[:-len(MODEL_SUFFIX)]]
                                      .gains.items()) if st["design"] == "model" else "—") + " | — |")
            continue
        c = summ[s.name]
        med = tus[res.seeds.index(st["median_seed"])]
        reproduced = all(res.train_check[(s.name, tu.seed)]["objective"] == tu.evaluations[tu.best]["objective"]
                         for tu in tus)
        bounds = "; ".join(f"seed {k}: {', '.join(v)}" for k, v in c["at_bounds"].items()) or "none"
        late = (f"{100 * c['late_improvement']:.1f} % in the last quarter" if math.isfinite(c["late_improvement"])
                else "a seed had no feasible point by ¾ of the budget")
        lines.append(f"| {s.name} | {len(tus[0].evaluations)} | "
                     + " / ".join(_f(x, ".4g") + ("" if res.feasible(s.name, k) else " (infeasible)")
                                  for x, k in zip(checks, res.seeds))
                     + ("" if reproduced else " (NOT reproduced)")
                     + f" | {'yes' if c['converged'] else '**no**'} ({late}) | "
                     + (f"{100 * c['spread']:.1f} %" if c["spread"] is not None else "—") + " | "
                     + ", ".join(f"{k} = {v:.5g}" for k, v in med.gains.items()) + f" | {bounds} |")
    not_conv = [n for n, c in summ.items() if not c["converged"]]
    lines += ["", ("Not converged: " + ", ".join(not_conv) + f" (raise tuning.generations; the budget is "
                   f"{spec.tuning.budget} per seed).") if not_conv else "Every tuned scheme converged."]
    if res.model_designs:
        lines += ["", "### Designed on the model, tuned on the rig", "",
                  "| scheme | model objective (linear model) | training score of the model design on the rig | "
                  "rig-tuned training score (median seed) |", "|---|---:|---:|---:|"]
        for name, d in res.model_designs.items():
            model = res.train_check[(f"{name}{MODEL_SUFFIX}", res.seeds[0])]["objective"]
            med = by[name]["median_seed"]
            lines.append(f"| {name} | {_f(d.model_objective, '.4g')} | {_f(model, '.4g')} | "
                         f"{_f(res.train_check[(name, med)]['objective'], '.4g')} |")
    return lines


def report_markdown(res: LeagueResult, rows: list[dict], table: list[dict]) -> str:
    lg, spec = res.league, res.league.spec
    t, red = spec.tuning, reduction_metrics(res)
    obj = " + ".join(f"{w:g}·{k}/passive" for k, w in t.objective.items())
    lim = ", ".join(f"{k} ≤ {v:g}" for k, v in spec.limits.items()) or "none"
    lines = [f"# League {spec.name}", "", spec.description, "",
             f"Every tuned scheme: pymoo {t.method.upper()}, population {t.population} × "
             f"{t.generations + 1} generations = **{t.budget} evaluations** per seed, **{len(res.seeds)} seed(s)** "
             f"({', '.join(map(str, res.seeds))}); objective mean over the training roads of ({obj}) / "
             f"{sum(t.objective.values()):g} (score 1 = passive, lower is better); limits: {lim}.", "",
             f"Training roads (the only roads the optimiser saw): {', '.join(r.name for r in spec.train)}. "
             f"Test roads: {', '.join(r.name for r in spec.test)}. Plants: "
             + ", ".join(f"{p} ({'; '.join(o) or 'as designed'})" for p, o in lg.plant_overrides.items()) + ".", "",
             "**Rules.** The limits hold on every training road (a design that breaks one there is infeasible; "
             "a scheme is ranked when most of its seeds' designs are feasible and no test road failed) and are "
             "checked on every test road too: a test road that breaks a limit scores its score × (1 + the sum of "
             "the relative excesses over the limits), the score of record. A scheme's score is the median over the "
             "seeds of its mean over the test roads; the interval beside it and every difference's interval are "
             f"{100 * LEVEL:g} % percentile bootstraps over the test roads and the seeds; a scheme whose difference "
             "from the one ranked above it has an interval holding 0 is tied with it (=).", ""]
    ranked = sorted((st for st in table if "rank" in st), key=lambda st: st["rank"])
    others = [st for st in table if "rank" not in st]
    lines += ["## League (nominal plant, test roads)", "",
              "Changes are of " + ", ".join(red) + " against passive and against the best non-AFC baseline of each "
              "road and seed (the feasible scheme, tuned on the rig or designed on the model, of least score there; "
              "a baseline against itself is 0 %): " + CHANGE_CONVENTION + "; median over the seeds of the mean "
              "over the roads / the worst road of any seed.", "",
              "| rank | scheme | score [interval] | worst seed | worst road | Δ vs the scheme above [interval] | "
              + " | ".join(f"{k} vs passive | {k} vs baseline" for k in red)
              + " | test roads breaking a limit | feasible seeds |",
              "|---:|---|---:|---:|---:|---:|" + "---:|---:|" * len(red) + "---|---:|"]
    for st in ranked + others:
        rank = (f"{st['rank']}" + ("=" if st.get("tied_with_above") else "")) if "rank" in st else \
            ("reference" if st["kind"] == "passive" else "infeasible" if not st["feasible"] else "failed")
        above = st.get("vs_above")
        lines.append(f"| {rank} | {st['scheme']}{_label(st)} | {_f(st['score'])}{_ci(st['score_ci'], False)} | "
                     f"{_f(st['score_worst_seed'])} | {_f(st['score_worst_road'])} | "
                     + (f"{above[0]:+.3g}{_ci(above[1:], False)}" if above else "—") + " | "
                     + " | ".join(f"{_pct(st[f'{k}_passive_mean'])} / {_pct(st[f'{k}_passive_worst'])} | "
                                  f"{_pct(st[f'{k}_baseline_mean'])} / {_pct(st[f'{k}_baseline_worst'])}" for k in red)
                     + f" | {len(st['test_limit_roads'])}" + (f" ({', '.join(st['test_limit_roads'])})"
                                                              if st["test_limit_roads"] else "")
                     + f" | {st['feasible_seeds']}/{st['seeds']} |")
    shown = [k for k in csv_metrics(res) if k != "lift_off_time"]
    lines += ["", "### Metrics (median over the seeds of the mean over the test roads / worst road, nominal plant)",
              "", "| scheme | " + " | ".join(shown) + " |", "|---|" + "---:|" * len(shown)]
    for st in table:
        lines.append(f"| {st['scheme']} | " + " | ".join(f"{_f(st[f'{k}_mean'])} / {_f(st[f'{k}_worst'])}"
                                                          for k in shown) + " |")
    infeasible = [(s, k) for s in res.schemes for k in res.seeds if not res.feasible(s.name, k)]
    lines += ["", "## Feasibility on the training roads", ""]
    if not infeasible:
        lines.append("Every design meets every limit on the training roads.")
    for s, k in infeasible:
        c = res.train_check[(s.name, k)]
        why = c["message"] or ", ".join(f"{m} over by {100 * v:.1f} %" for m, v in c["constraints"].items() if v > 0)
        lines.append(f"- **{s.name}, seed {k}: infeasible** — {why}.")
    deg = _degradation(res, rows)
    plants = list(lg.plant_overrides)[1:]
    if plants:
        lines += ["", "## Plant changes the designs did not know", "",
                  "Mean change of the score over the test roads and seeds against the nominal plant (positive: "
                  "worse); the score is against the passive rig of the same changed plant.", "",
                  "| scheme | " + " | ".join(plants) + " |", "|---|" + "---:|" * len(plants)]
        for s in res.schemes:
            lines.append(f"| {s.name} | " + " | ".join(_pct(deg[s.name][p]) for p in plants) + " |")
    lines += _claim_lines(res, table)
    lines += _tuning_lines(res, table)
    return "\n".join(lines) + "\n"


def league_figure(res: LeagueResult, table: list[dict], rows: list[dict]) -> bytes:
    """Left: change vs passive per scheme (median over the seeds of the mean over the test roads, its
    interval as an error bar; negative = better; ranked; infeasible grey); right: degradation."""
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
        vals = np.array([st[f"{k}_passive_mean"] or 0.0 for st in order])
        ci = [st[f"{k}_passive_ci"] or (v, v) for st, v in zip(order, vals)]
        err = np.array([[max(0.0, v - c[0]) for v, c in zip(vals, ci)], [max(0.0, c[1] - v) for v, c in zip(vals, ci)]])
        colors = [scheme_colour[st["scheme"]] if st.get("rank") else "0.75" for st in order]
        # The metric by hatching (the colour is the scheme's); the legend's patch is neutral.
        ax.barh(y + (j - (len(red) - 1) / 2) * h, vals, h, color=colors, hatch=hatches[j % len(hatches)],
                edgecolor="0.2", linewidth=0.5, xerr=err, error_kw={"elinewidth": 0.8, "capsize": 2})
    ax.set_yticks(y, [(f"{st['rank']}{'=' if st.get('tied_with_above') else ''}. " if st.get("rank") else "")
                      + st["scheme"] + ("" if st["feasible"] else " (infeasible)")
                      + (f" (over a limit on {len(st['test_limit_roads'])} test road"
                         f"{'s' if len(st['test_limit_roads']) > 1 else ''})" if st["test_limit_roads"] else "")
                      for st in order], fontsize=8)
    ax.invert_yaxis()
    claim = ax.axvline(-res.league.spec.claim.vs_passive, color="k", ls="--", lw=1, label="claim vs passive")
    ax.set_xlabel(f"change vs passive [%] (negative = better)\nmedian of {len(res.seeds)} seed(s), "
                  f"test-road mean, {100 * LEVEL:g} % interval", fontsize=9)
    from matplotlib.patches import Patch
    keys = [Patch(facecolor="white", edgecolor="0.2", hatch=hatches[j % len(hatches)], label=k)
            for j, k in enumerate(red)]
    # Above the axes: inside, "best" can still cover a bar's end.
    ax.legend(handles=keys + [claim], loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=3, fontsize=8,
              frameon=False)
    ax.set_title(f"{res.league.spec.name}: {res.league.spec.tuning.budget} evaluations per scheme and seed",
                 pad=22)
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
        ax2.set_yticks(range(len(order)), [st["scheme"] for st in order], fontsize=8)
        ax2.set_title("score change under plant changes [%] (+: worse)")
        fig.colorbar(im, ax=ax2, shrink=0.8)
    fig.tight_layout()
    return png_bytes(fig)


def convergence_figure(res: LeagueResult) -> bytes | None:
    """Per tuned scheme, the best training score against the evaluations, one line per seed (the
    module rule's last quarter shaded); None when nothing was tuned."""
    tuned = [s for s in res.schemes if res.tuning[s.name][0].tuned]
    if not tuned:
        return None
    plt = pyplot()
    summ = tuning_summary(res)
    cols = min(4, len(tuned))
    rows_n = math.ceil(len(tuned) / cols)
    fig, axes = plt.subplots(rows_n, cols, figsize=(3.2 * cols, 2.4 * rows_n + 0.6), squeeze=False)
    for ax, s in zip(axes.flat, tuned):
        n, never = 0, []
        for tu in res.tuning[s.name]:
            c = tu.best_so_far()
            n = len(c)
            ax.plot(np.arange(1, n + 1), c, lw=1.2, label=f"seed {tu.seed}")
            if not any(math.isfinite(v) for v in c):
                never.append(tu.seed)
        ax.axvspan(math.ceil(0.75 * n), n, color="0.9", zorder=0)
        ax.set_xlim(1, max(n, 2))
        if never:
            ax.text(0.5, 0.5, f"no feasible point: seed {', '.join(map(str, never))}", transform=ax.transAxes,
                    ha="center", va="center", fontsize=8, color="tab:red")
        ok = summ[s.name]["converged"]
        ax.set_title(f"{s.name}: {'converged' if ok else 'NOT converged'}", fontsize=9,
                     color="k" if ok else "tab:red")
        ax.set_xlabel("evaluations", fontsize=8)
        ax.set_ylabel("best training score", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6)
    for ax in list(axes.flat)[len(tuned):]:
        ax.set_visible(False)
    fig.suptitle(f"{res.league.spec.name}: best feasible training score so far (lower is better); "
                 "shaded: the last quarter", fontsize=10)
    fig.tight_layout()
    return png_bytes(fig)


def tuned_scenarios(res: LeagueResult, table: list[dict], command: str) -> dict[str, str]:
    """Per non-passive scheme, a runnable scenario: passive and the scheme with its median seed's
    gains on the first test road."""
    lg, spec = res.league, res.league.spec
    road = spec.test[0]
    seed_of = {st["scheme"]: st["median_seed"] for st in table}
    out = {}
    for s in res.schemes:
        if s.kind == "passive":
            continue
        seed = seed_of[s.name]
        tu = res.tuning[s.name][res.seeds.index(seed)]
        raw = _absolute_paths(lg.raw(s, road, x=tu.x), Path(lg.base_dir))
        raw["controllers"] = [{"kind": "passive"}] + raw["controllers"]
        raw["name"] = f"{spec.name}_{s.name}"
        gains = ", ".join(f"{k} = {v!r}" for k, v in tu.gains.items()) or "none tuned (as given)"
        raw["description"] = f"{s.name} with the gains of league {spec.name} on {road.name}"
        how = (f"gains chosen by pymoo {spec.tuning.method.upper()} ({spec.tuning.budget} evaluations, seed {seed}: "
               f"the median of {len(res.seeds)} seed(s)) on the training roads "
               f"{', '.join(r.name for r in spec.train)}" if tu.tuned else
               "designed on the linear model only (afc_mujoco.model_design), not tuned on the rig"
               if design_of(res, s.name) == "model" else "as the suite gives it")
        header = (f"Written by `{command}`: scheme {s.name!r} ({s.kind}), {how}.\nGains: {gains}\n"
                  + ("" if res.feasible(s.name, seed) else "INFEASIBLE: these gains break the league's limits.\n")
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
        conv = convergence_figure(res)
        if conv is not None:
            files["convergence.png"] = conv
    tuned = tuned_scenarios(res, table, command)
    lg = res.league
    summ = tuning_summary(res)
    manifest = {"command": "league", "suite": lg.spec.name, "suite_file": lg.source, "suite_sha256": lg.sha256,
                "seed": lg.spec.seed, "seeds": res.seeds,
                "executor": res.executor, "budget_per_scheme": lg.spec.tuning.budget,
                "evaluations": {n: [len(t.evaluations) for t in ts] for n, ts in res.tuning.items()},
                "converged": {n: c["converged"] for n, c in summ.items()},
                "model_designs": {n: {"u": d.u, "gains": d.gains, "model_objective": d.model_objective,
                                      "model_constraints": d.model_constraints, "evaluations": d.evaluations,
                                      "notes": list(getattr(d, "notes", []))}
                                  for n, d in res.model_designs.items()},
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
