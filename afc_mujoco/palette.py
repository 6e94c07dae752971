"""One colour per run name, in every figure and in the recording.

A run named after a shipped controller kind (the default name of a run is its kind)
has a fixed colour (:data:`FIXED`: matplotlib's ``tab10`` hues, so the headline's
first runs keep the colours they always had in ``responses.png``).  Any other name
(``pid_seed_gains``, a user's run) takes a colour of :data:`POOL` chosen by a
CRC-32 of its name, so the same name gets the same colour in every figure, every
process and every recording.  :func:`colours` colours the runs of one result
together: a name whose pool colour another run of the same result already holds
moves to the next free one (deterministic, by the order of the runs), so two runs
of one figure never share a colour while the pool lasts.

Colours are RGB triples of 0-255 integers (what rerun takes); :func:`mpl` gives
matplotlib's ``#rrggbb``.  Both the white background of the figures and the dark one
of the rerun viewer show every colour here (no near-white, no near-black).
"""

from __future__ import annotations

import zlib
from collections.abc import Iterable

__all__ = ["FIXED", "POOL", "colour", "colours", "mpl", "mpl_colours", "CORNER_SUFFIXES"]

RGB = tuple[int, int, int]

#: Run name (a controller kind) -> its colour.
FIXED: dict[str, RGB] = {
    "passive": (31, 119, 180),       # blue
    "pid": (255, 127, 14),           # orange
    "lqr": (44, 160, 44),            # green
    "pid_afc": (214, 39, 40),        # red
    "skyhook_afc": (148, 103, 189),  # purple
    "skyhook": (140, 86, 75),        # brown
    "sanafc": (227, 119, 194),       # pink
    "afcis": (23, 190, 207),         # cyan
    "hinf": (188, 189, 34),          # olive
    "flafc": (127, 127, 127),        # grey
}

#: Colours of every other name (``Dark2``-like hues, none near one of :data:`FIXED`).
POOL: tuple[RGB, ...] = (
    (27, 158, 119), (231, 41, 138), (102, 166, 30), (166, 118, 29), (188, 143, 143),
    (70, 60, 200), (160, 60, 110),
)

#: Suffixes of a half car's corner views (``"pid front"``): coloured as their run.
CORNER_SUFFIXES = (" front", " rear")


def _base(name: str) -> str:
    for s in CORNER_SUFFIXES:
        if name.endswith(s) and len(name) > len(s):
            return name[: -len(s)]
    return name


def colour(run_name: str) -> RGB:
    """The colour of ``run_name`` on its own: :data:`FIXED` by name, else a CRC-32 pick of
    :data:`POOL` (by name, not by controller kind: ``pid_seed_gains`` beside ``pid`` must not
    share its orange).  A corner view ``"<run> front"`` is coloured as ``<run>``."""
    name = _base(run_name)
    if name in FIXED:
        return FIXED[name]
    return POOL[zlib.crc32(name.encode("utf-8")) % len(POOL)]


def colours(run_names: Iterable[str]) -> dict[str, RGB]:
    """{name: colour} for the runs of one result, in their order: fixed names first keep theirs,
    then each other name its :func:`colour`, or, if a run before it holds that one, the next
    pool colour no run holds (cycling when the pool is used up)."""
    names = list(run_names)
    out: dict[str, RGB] = {}
    taken = {FIXED[_base(n)] for n in names if _base(n) in FIXED}
    by_base: dict[str, RGB] = {}
    for n in names:
        b = _base(n)
        if b in FIXED:
            out[n] = FIXED[b]
            continue
        if b not in by_base:
            c = colour(b)
            if c in taken:
                start = POOL.index(c)
                free = [POOL[(start + k) % len(POOL)] for k in range(1, len(POOL))]
                c = next((p for p in free if p not in taken), c)
            by_base[b] = c
            taken.add(c)
        out[n] = by_base[b]
    return out


def mpl(rgb: RGB) -> str:
    """``#rrggbb`` of an RGB triple (matplotlib's colour)."""
    return "#{:02x}{:02x}{:02x}".format(*rgb)


def mpl_colours(run_names: Iterable[str]) -> dict[str, str]:
    """:func:`colours` as matplotlib colours."""
    return {n: mpl(c) for n, c in colours(run_names).items()}
