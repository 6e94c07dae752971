"""The summary a user reads after ``afc-mujoco run``: one row per run, the
headline metrics with units, and the ISO 2631-1 Wk comfort value against the
passive run and against the best baseline, fitted to the terminal's width.

The complete tables (every metric, RMS and peak) are in the output folder
(``comparison.md``, ``comparison.csv``, ``metrics.json``), never on the screen.

A half car's summary (:data:`HALF_CAR_COLUMNS`): the Wk comfort value and
acceleration of the heave at the centre of mass, the ISO 2631-1 We-weighted
pitch acceleration, and the worse corner's suspension deflection, tyre load and
strut force.
"""

from __future__ import annotations

import shutil

__all__ = ["summary_table", "best_baseline", "COLUMNS", "HALF_CAR_COLUMNS"]

#: (metric key or derived column, header, unit), in the order they are dropped
#: last to first when the terminal is too narrow.
COLUMNS = (
    ("body_acc_wk_rms", "Wk comfort", "m/s²"),
    ("wk_vs_passive", "vs passive", "%"),
    ("wk_vs_best", "vs best base", "%"),
    ("body_acc_rms", "body acc", "m/s²"),
    ("susp_defl_rms", "susp defl", "m"),
    ("dynamic_tyre_load_ratio", "tyre load", "-"),
    ("f_act_rms", "strut force", "N"),
)

#: A half car's columns, dropped last to first as :data:`COLUMNS`.
HALF_CAR_COLUMNS = (
    ("body_acc_wk_rms", "Wk comfort", "m/s²"),
    ("wk_vs_passive", "vs passive", "%"),
    ("wk_vs_best", "vs best base", "%"),
    ("body_acc_rms", "heave acc", "m/s²"),
    ("pitch_acc_we_rms", "pitch We", "rad/s²"),
    ("susp_defl_rms", "susp defl", "m"),
    ("dynamic_tyre_load_ratio", "tyre load", "-"),
    ("f_act_rms", "strut force", "N"),
)

#: Longest run name shown (longer ones are cut with "…").
MAX_NAME = 24


def _is_afc(kind: str) -> bool:
    return "afc" in kind


def best_baseline(result) -> str | None:
    """The non-AFC, non-passive run with the lowest Wk comfort value (None if there is none)."""
    cands = [(r.metrics.get("body_acc_wk_rms", float("inf")), n) for n, r in result.runs.items()
             if r.controller != "passive" and not _is_afc(r.controller)]
    return min(cands)[1] if cands else None


def _passive(result) -> str | None:
    return next((n for n, r in result.runs.items() if r.controller == "passive"), None)


def _change(x: float, base: float | None) -> str:
    """Wk change against a baseline [%] (:func:`afc_mujoco.metrics.change_pct`, the convention of
    every comparison file): negative = more comfortable."""
    from .metrics import change_pct
    pct = change_pct(x, base)
    return "" if pct is None else f"{pct:+.1f}"


def _cell(key: str, run, result, passive, best) -> str:
    m = run.metrics
    if key == "wk_vs_passive":
        return _change(m.get("body_acc_wk_rms", float("nan")),
                       result.runs[passive].metrics.get("body_acc_wk_rms") if passive else None)
    if key == "wk_vs_best":
        return _change(m.get("body_acc_wk_rms", float("nan")),
                       result.runs[best].metrics.get("body_acc_wk_rms") if best else None)
    v = m.get(key)
    return "" if v is None else f"{v:.4g}"


def summary_table(result, width: int | None = None) -> str:
    """The run summary as text at most ``width`` characters wide (default: the
    terminal's, ``COLUMNS`` honoured, 100 when unknown)."""
    if width is None:
        width = shutil.get_terminal_size((100, 24)).columns
    passive, best = _passive(result), best_baseline(result)
    sc = getattr(result, "scenario", None)
    half = bool(getattr(getattr(sc, "rig", None), "half_car", False))
    cols = [c for c in (HALF_CAR_COLUMNS if half else COLUMNS) if not (c[0] == "wk_vs_passive" and passive is None)
            and not (c[0] == "wk_vs_best" and best is None)]
    names = [n if len(n) <= MAX_NAME else n[:MAX_NAME - 1] + "…" for n in result.runs]
    name_w = max(3, *(len(n) for n in names))
    table = {key: [_cell(key, r, result, passive, best) for r in result.runs.values()] for key, _, _ in cols}
    widths = {key: max(len(head), len(f"[{unit}]"), *(len(v) for v in table[key])) for key, head, unit in cols}
    while cols and name_w + sum(widths[k] + 2 for k, _, _ in cols) > width:
        cols.pop()   # the least important column first
    lines = [f"{'run':<{name_w}}" + "".join(f"  {h:>{widths[k]}}" for k, h, _ in cols),
             f"{'':<{name_w}}" + "".join(f"  {'[' + u + ']':>{widths[k]}}" for k, _, u in cols)]
    for i, name in enumerate(names):
        lines.append(f"{name:<{name_w}}" + "".join(f"  {table[k][i]:>{widths[k]}}" for k, _, _ in cols))
    notes = []
    if any(k == "wk_vs_passive" for k, _, _ in cols) or any(k == "wk_vs_best" for k, _, _ in cols):
        notes.append("Wk comfort: ISO 2631-1 weighted body acceleration RMS; vs passive / vs best base: "
                     "change [%], negative = better (as in comparison.md/.csv and metrics.json)")
    if best is not None and any(k == "wk_vs_best" for k, _, _ in cols):
        notes.append(f"best baseline: {best} (lowest Wk of the non-AFC schemes)")
    if half:
        notes.append("half car: Wk and heave acc at the centre of mass, pitch We the ISO 2631-1 weighted pitch "
                     "acceleration; susp defl, tyre load, strut force the worse corner's (RMS)")
    return "\n".join([*lines, *(_wrap(n, width) for n in notes)])


def _wrap(text: str, width: int) -> str:
    import textwrap
    return "\n".join(textwrap.wrap(text, width=max(20, width), break_long_words=False))
