"""Road profiles: the contract over every kind, the seed's values, errors, ISO 8608 PSD."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from afc_mujoco import roads
from afc_mujoco.roads import ROAD_KINDS, RoadError, make_road

GD_C = 256e-6  # ISO 8608 class C, Gd(n0) [m³]


@pytest.fixture
def road_csv(tmp_path):
    """A smooth 2 cm hump sampled every 50 ms, starting and ending at rest."""
    t = np.linspace(0.0, 4.0, 81)
    z = 0.02 * np.sin(np.pi * t / 4.0) ** 2
    path = tmp_path / "road.csv"
    path.write_text("# a test road\nt,z_r\n" + "".join(f"{a:.17g},{b:.17g}\n" for a, b in zip(t, z)))
    return path, t, z


def default_road(kind, road_csv):
    params = {"path": str(road_csv[0]), "start": 1.0} if kind == "csv" else {}
    return make_road(kind, params, seed=7)


# --------------------------------------------------------------------------- contract, every kind

T_GRID = np.arange(0.0, 10.0, 2e-5)  # 10 s at 20 µs


@pytest.mark.parametrize("kind", sorted(ROAD_KINDS))
def test_contract_shapes_finite_and_zero_before_start(kind, road_csv):
    road = default_road(kind, road_csv)
    for t in (np.linspace(-1.0, 12.0, 1301), np.linspace(0, 5, 12).reshape(3, 4), np.float64(2.3)):
        out = road(t)
        assert len(out) == 3
        for a in out:
            assert np.shape(a) == np.shape(t) and np.all(np.isfinite(a))
    start = road.start + getattr(road, "_t0", 0.0)
    before = np.linspace(-5.0, start, 2001, endpoint=False)
    for a in road(before):
        assert np.all(a == 0.0)


@pytest.mark.parametrize("kind", sorted(ROAD_KINDS))
def test_contract_no_jumps(kind, road_csv):
    """Mean-value bound on a 20 µs grid: |Δz| <= max|ż| Δt and |Δż| <= max|z̈| Δt (+1 %).

    A jump in z (or ż) of size J would need max|ż| >= J/Δt: it fails this at any J > ~1e-7 m.
    """
    z, zd, zdd = default_road(kind, road_csv)(T_GRID)
    dt = T_GRID[1] - T_GRID[0]
    assert np.all(np.isfinite(zdd))
    assert np.max(np.abs(np.diff(z))) <= 1.01 * np.max(np.abs(zd)) * dt + 1e-15
    assert np.max(np.abs(np.diff(zd))) <= 1.01 * np.max(np.abs(zdd)) * dt + 1e-15


@pytest.mark.parametrize("kind", sorted(ROAD_KINDS))
def test_contract_derivatives_consistent(kind, road_csv):
    """Central differences with h = 1e-6 s on 20 001 times over 0..10 s.

    Tolerance: for f with a Lipschitz derivative (constant L), |(f(t+h) − f(t−h))/2h − f'(t)|
    <= L h/2.  For z, L = max|z̈|; for ż, L is the Lipschitz constant of z̈ measured on the
    20 µs grid (z⃛ is bounded but jumps where the quintic edges begin and end, and the
    splines are piecewise cubic).  A wrong factor or sign in ż or z̈ misses by O(|ż|), O(|z̈|).
    """
    road = default_road(kind, road_csv)
    _, _, zdd_grid = road(T_GRID)
    lip_zdd = 1.1 * np.max(np.abs(np.diff(zdd_grid))) / (T_GRID[1] - T_GRID[0])
    t = np.linspace(0.0, 10.0, 20001)
    h = 1e-6
    zp, zdp, _ = road(t + h)
    zm, zdm, _ = road(t - h)
    _, zd, zdd = road(t)
    assert np.max(np.abs(zd)) > 0 and np.max(np.abs(zdd)) > 0
    roundoff = 1e-15 / h
    tol_zd = 0.5 * h * np.max(np.abs(zdd_grid)) + roundoff * np.max(np.abs(zp))
    tol_zdd = 0.5 * h * lip_zdd + roundoff * np.max(np.abs(zdp))
    assert np.max(np.abs((zp - zm) / (2 * h) - zd)) <= tol_zd
    assert np.max(np.abs((zdp - zdm) / (2 * h) - zdd)) <= tol_zdd
    assert tol_zd < 1e-3 * np.max(np.abs(zd)) and tol_zdd < 1e-2 * np.max(np.abs(zdd))  # still sharp


@pytest.mark.parametrize("kind", sorted(ROAD_KINDS))
def test_contract_deterministic(kind, road_csv):
    a = default_road(kind, road_csv)(T_GRID[::50])
    b = default_road(kind, road_csv)(T_GRID[::50])
    for x, y in zip(a, b):
        assert np.array_equal(x, y)


@settings(max_examples=30, deadline=None)
@given(height=st.floats(-0.1, 0.1), start=st.floats(0.0, 2.0), rise=st.floats(0.005, 0.5),
       plateau=st.floats(0.0, 1.0), t=st.floats(-1.0, 5.0))
def test_bump_derivatives_property(height, start, rise, plateau, t):
    road = make_road("bump", {"height": height, "start": start, "rise_time": rise, "plateau": plateau,
                              "fall_time": rise})
    # Bounds of the quintic edge: |z̈| <= 5.78 H/T², |z⃛| <= 60 H/T³; error <= L h/2 (see above).
    h = 1e-4 * rise
    (zp, zdp, _), (zm, zdm, _), (_, zd, zdd) = road(t + h), road(t - h), road(t)
    H = abs(height)
    assert abs((zp - zm) / (2 * h) - zd) <= 0.5 * h * 5.78 * H / rise**2 + 1e-12
    assert abs((zdp - zdm) / (2 * h) - zdd) <= 0.5 * h * 60.0 * H / rise**3 + 1e-9


# --------------------------------------------------------------------------- the seed's profiles


def test_bump_default_is_seed_ch2_4cm():
    road = make_road("bump", {})
    z, zd, zdd = road(np.linspace(0, 5, 50001))
    assert z.max() == pytest.approx(0.04, abs=1e-12)
    t_top = road.start + road.rise_time + 0.5 * road.plateau
    assert road(t_top)[0] == pytest.approx(0.04)
    assert road(10.0)[0] == 0.0
    # Quintic smoothstep peaks: ż = 1.875 h/T, |z̈| = 10/√3 h/T².
    assert zd.max() == pytest.approx(1.875 * 0.04 / 0.05, rel=1e-6)
    assert np.abs(zdd).max() == pytest.approx(10 / np.sqrt(3) * 0.04 / 0.05**2, rel=1e-4)


def test_step_default_is_seed_ch5_6cm():
    road = make_road("step", {})
    assert road.rise_time == 0.05
    z, zd, zdd = road(np.array([0.99, 1.025, 1.05, 30.0]))
    assert z[0] == 0.0 and z[1] == pytest.approx(0.03) and z[2] == pytest.approx(0.06) and z[3] == 0.06
    assert zd[3] == 0.0 and zdd[3] == 0.0


def test_three_bumps_default_is_seed_ch3():
    road = make_road("three_bumps", {})
    assert road.heights == (0.02, 0.03, 0.01)
    tops = [road.start + i * road.spacing + road.rise_time + 0.5 * road.plateau for i in range(3)]
    assert road(np.array(tops))[0] == pytest.approx([0.02, 0.03, 0.01])
    gaps = [road.start + i * road.spacing - 0.1 for i in (1, 2)]
    assert np.all(road(np.array(gaps))[0] == 0.0)


def test_three_bumps_accepts_list_from_toml():
    road = make_road("three_bumps", {"heights": [0.01, 0.02]})
    assert road.heights == (0.01, 0.02) and hash(road)


def test_bang_bang_default_is_seed_ch6_8cm():
    road = make_road("bang_bang", {})
    z = road(np.linspace(0, 6, 60001))[0]
    assert z.max() == pytest.approx(0.08) and z.min() == pytest.approx(-0.08)
    assert np.argmax(z) < np.argmin(z)  # up first
    assert road(6.0)[0] == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize("amplitude, frequency", [(0.035, 1.5), (0.0125, 0.8)])  # seed ch. 7
def test_sine_seed_ch7_amplitude_frequency_and_ramp(amplitude, frequency):
    params = {} if frequency == 1.5 else {"amplitude": amplitude, "frequency": frequency}
    road = make_road("sine", params)
    assert (road.amplitude, road.frequency) == (amplitude, frequency)
    crests = road.start + (np.arange(0, 12) + 0.25) / frequency
    crests = crests[crests > road.start + road.ramp_time]
    z, zd, _ = road(crests)
    assert z == pytest.approx(np.full_like(z, amplitude), rel=1e-12)
    assert zd == pytest.approx(np.zeros_like(zd), abs=1e-12)
    z0, zd0, zdd0 = road(np.array([0.0, 1e-4]))
    assert z0[0] == zd0[0] == zdd0[0] == 0.0  # starts from rest: no velocity jump
    assert abs(zd0[1]) < 1e-6


def test_square_levels_and_first_half_edge():
    road = make_road("square", {"amplitude": 0.02, "frequency": 0.5, "rise_time": 0.05})
    z = road(np.array([0.5, 1.5, 2.5, 3.5, 4.5]))[0]
    assert z == pytest.approx([0.02, -0.02, 0.02, -0.02, 0.02])
    assert road(0.025)[0] == pytest.approx(0.01)  # first edge 0 → +A
    assert road(1.025)[0] == pytest.approx(0.0)  # later edges +A → −A


def test_chirp_sweeps_and_ends_at_zero():
    road = make_road("chirp", {"f0": 1.0, "f1": 5.0, "duration": 10.0, "amplitude": 0.01})
    t = np.linspace(0, 10, 200001)
    z = road(t)[0]
    up = np.flatnonzero(np.diff(np.signbit(z)) & (t[1:] > 1) & (t[1:] < 9))
    tc = t[up] - z[up] * (t[up + 1] - t[up]) / (z[up + 1] - z[up])  # interpolated zero crossings
    f_measured = 0.5 / np.diff(tc)
    f_expected = 1.0 + 0.4 * 0.5 * (tc[1:] + tc[:-1])  # f0 + (f1 − f0) τ / duration
    assert f_measured == pytest.approx(f_expected, rel=0.01)
    assert np.abs(z).max() <= 0.01 + 1e-15
    after = road(np.linspace(10.0, 20.0, 101))
    assert all(np.all(a == 0.0) for a in after)


def test_pothole_width_from_length_and_speed():
    road = make_road("pothole", {"depth": 0.05, "length": 1.0, "speed": 10.0, "rise_time": 0.02})
    z = road(np.array([1.05, 1.0 + 0.1 + 1e-3]))[0]
    assert z[0] == pytest.approx(-0.05) and z[1] == 0.0
    default = make_road("pothole", {})
    assert default(np.linspace(0, 3, 30001))[0].min() == pytest.approx(-0.03)


# --------------------------------------------------------------------------- csv


def test_csv_interpolates_and_holds(road_csv):
    path, t, z = road_csv
    road = make_road("csv", {"path": path, "start": 0.5})  # a pathlib.Path is accepted too
    zi, zdi, _ = road(t + 0.5)
    assert zi == pytest.approx(z, abs=1e-15)
    assert zdi[0] == 0.0 and zdi[-1] == pytest.approx(0.0, abs=1e-15)  # clamped: at rest at both ends
    assert road(100.0)[0] == pytest.approx(z[-1]) and road(100.0)[1] == 0.0


def _write(tmp_path, text):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize("text, expected", [
    ("t,z_r\n0,0\n0.1,0.01\n0.1,0.02\n", r"line 4: t = 0.1 s is not greater than the previous"),
    ("t,z_r\n0,0\n0.2,0.01\n0.1,0.02\n", r"line 4: .*strictly increasing"),
    ("t,z_r\n0,0\n", r"1 data row\(s\); need at least 2"),
    ("t,z_r\n", r"0 data row"),
    ("", r"empty file"),
    ("t,z_r\n0,0\n0.1,nan\n", r"line 3: z_r is nan"),
    ("t,z_r\n0,0\n0.1,abc\n", r"line 3: z_r = 'abc' is not a number"),
    ("time,z_r\n0,0\n0.1,0\n", r"line 1: missing column\(s\) 't'"),
    ("# comment\nt,z\n0,0\n0.1,0\n", r"line 2: missing column\(s\) 'z_r'"),
    ("t,z_r\n0,0\n0.1\n", r"line 3: 1 field\(s\), the header has 2"),
    ("t,z_r\n0,0.01\n0.1,0.02\n", r"line 2: the first z_r is 0.01 m; it must be 0"),
])
def test_csv_errors_name_file_and_line(tmp_path, text, expected):
    path = _write(tmp_path, text)
    with pytest.raises(RoadError, match=expected) as err:
        make_road("csv", {"path": path})
    assert path in str(err.value)


def test_csv_missing_file(tmp_path):
    with pytest.raises(RoadError, match=r"nope\.csv: cannot read"):
        make_road("csv", {"path": str(tmp_path / "nope.csv")})


# --------------------------------------------------------------------------- make_road errors


@pytest.mark.parametrize("kind, params, expected", [
    ("bumpy", {}, r"unknown road kind 'bumpy'; known kinds: bang_bang, bump, chirp, csv, iso8608"),
    ("bump", {"hieght": 0.1}, r"unknown parameter\(s\) hieght; allowed: height, start, rise_time"),
    ("step", {"rise_time": -0.1}, r"road 'step': rise_time must be > 0 \[s\], got -0.1"),
    ("step", {"rise_time": 0.0}, r"rise_time must be > 0"),
    ("step", {"height": float("nan")}, r"height must be a finite number \[m\], got nan"),
    ("step", {"height": "5cm"}, r"height must be a finite number \[m\], got '5cm'"),
    ("step", {"height": True}, r"height must be a finite number"),
    ("bump", {"start": -1.0}, r"start must be >= 0 \[s\]"),
    ("sine", {"frequency": 0.0}, r"frequency must be > 0 \[Hz\]"),
    ("three_bumps", {"spacing": 0.1}, r"spacing must be >= 2\*rise_time \+ plateau = 0.6"),
    ("three_bumps", {"heights": []}, r"heights must be a non-empty list"),
    ("three_bumps", {"heights": [0.01, "x"]}, r"heights must be a finite number"),
    ("square", {"frequency": 20.0}, r"rise_time must be <= half a period = 0.025"),
    ("chirp", {"duration": 0.5}, r"2\*ramp_time must be <= duration"),
    ("pothole", {"width": 0.1, "length": 1.0}, r"either width or length and speed"),
    ("pothole", {"length": 1.0}, r"length 1 m needs a speed \[m/s\] \(width = length / speed\): give speed"),
    ("pothole", {"speed": 5.0}, r"speed needs length \[m\]"),
    ("pothole", {"width": 0.04}, r"width 0.04 \[s\] must be >= 2\*rise_time"),
    ("csv", {}, r"missing required parameter\(s\) path"),
    ("iso8608", {"road_class": "Z"}, r"road_class must be one of A, B, C, D, E, F, G, H, got 'Z'"),
    ("iso8608", {"seed": 1.5}, r"seed must be an integer"),
    ("iso8608", {"n_min": 3.0}, r"n_max \(2.83\) must be > n_min \(3\)"),
    ("iso8608", {"length": 10.0, "n_max": 0.15}, r"length 10 m resolves fewer than 2 frequencies"),
    ("iso8608", {"duration": 1.0}, r"2\*ramp_time \(2 s\) must be <= duration = 1 \[s\]"),
])
def test_make_road_errors(kind, params, expected):
    with pytest.raises(ValueError, match=expected):
        make_road(kind, params, seed=None)


def test_seed_argument_and_conflict():
    a = make_road("iso8608", {"duration": 10.0}, seed=5)
    b = make_road("iso8608", {"duration": 10.0, "seed": 5}, seed=None)
    assert a == b
    with pytest.raises(RoadError, match="differs from the scenario seed"):
        make_road("iso8608", {"seed": 4}, seed=5)
    assert make_road("step", {}, seed=5) == make_road("step", {})  # ignored by deterministic kinds


def test_describe_lists_every_kind_and_parameter():
    text = roads.describe()
    for kind, cls in ROAD_KINDS.items():
        assert f"{kind}:" in text
    for name in ("rise_time", "road_class", "ramp_time", "heights", "path"):
        assert name in text
    assert "[m/s]" in text and "(required)" in text


# --------------------------------------------------------------------------- ISO 8608


def test_iso8608_deterministic_per_seed_and_ramped_from_zero():
    t = np.linspace(0.0, 20.0, 4001)
    a = make_road("iso8608", {"duration": 20.0}, seed=1)
    b = make_road("iso8608", {"duration": 20.0}, seed=1)
    c = make_road("iso8608", {"duration": 20.0}, seed=2)
    assert np.array_equal(a(t)[0], b(t)[0])
    assert not np.allclose(a(t)[0], c(t)[0])
    for x in a(np.array([0.0, 20.0, 25.0])):
        assert np.all(x == 0.0)


def test_iso8608_shorter_run_sees_the_same_road():
    """``duration`` only ramps the road out: before that, the road is the endless one."""
    t = np.linspace(0.0, 9.0, 1801)
    endless = make_road("iso8608", {}, seed=4)
    short = make_road("iso8608", {"duration": 10.0}, seed=4)
    for x, y in zip(endless(t), short(t)):
        assert np.array_equal(x, y)
    assert np.all(short(np.array([10.0, 11.0]))[0] == 0.0)
    period = endless.length / endless.speed  # the profile repeats every length/speed seconds
    late = np.linspace(5.0, 6.0, 11)
    for x, y in zip(endless(late + period), endless(late)):
        assert x == pytest.approx(y, rel=1e-9, abs=1e-12)
    # no jump where the profile wraps around (x = length): mean-value bound over 2 µs
    (z0, zd0, _), (z1, zd1, _) = endless(period - 1e-6), endless(period + 1e-6)
    _, _, zdd_near = endless(np.linspace(period - 0.01, period + 0.01, 2001))
    assert abs(z1 - z0) <= 2e-6 * 1.01 * max(abs(zd0), abs(zd1)) + 1e-12
    assert abs(zd1 - zd0) <= 2e-6 * 1.01 * np.max(np.abs(zdd_near)) + 1e-9


def test_iso8608_class_values_from_csv():
    assert roads.iso8608_classes() == pytest.approx(
        {c: 16e-6 * 4**i for i, c in enumerate("ABCDEFGH")})
    assert make_road("iso8608", {"road_class": "D", "duration": 10.0}).gd_n0 == 1024e-6


OCTAVES = 0.011 * 2.0 ** np.arange(9)  # 8 octave bands spanning 0.011 .. 2.82 cycles/m


def _band_power(gd_n0, a, b):
    return gd_n0 * 0.1**2 * (1.0 / a - 1.0 / b)  # ∫ Gd(n0) (n/n0)^-2 dn over [a, b] [m²]


def test_iso8608_cosine_amplitudes_match_gd():
    """Direct: each cosine stands for the cell n_k ± Δn/2 (Δn = 1/length);
    Σ a_k²/2 over the cells in each octave band vs ∫ Gd dn over those cells, within 0.1 %
    (midpoint rule), and a_k = sqrt(2 Gd(n_k) Δn) exactly."""
    road = make_road("iso8608", {"road_class": "C", "length": 2000.0}, seed=0)
    n, amp, phase = road.components()
    dn = 1.0 / 2000.0
    assert n.min() >= 0.011 and n.max() <= 2.83 and np.allclose(np.diff(n), dn)
    assert np.all((phase >= 0) & (phase < 2 * np.pi))
    assert amp == pytest.approx(np.sqrt(2 * GD_C * (n / 0.1) ** -2 * dn), rel=1e-12)
    for a, b in zip(OCTAVES[:-1], OCTAVES[1:]):
        sel = (n >= a) & (n < b)
        lo, hi = n[sel][0] - dn / 2, n[sel][-1] + dn / 2
        assert np.sum(amp[sel] ** 2 / 2) == pytest.approx(_band_power(GD_C, lo, hi), rel=1e-3)


def test_iso8608_welch_psd_matches_gd_in_octave_bands():
    """Welch: a 20 km class C road (length 20 km, 1000 s at 20 m/s, seed 3), the ramp-in left out,
    sampled every 1/(4·2.83) m; Hann segments of 1000 m (resolution 0.001 cycles/m),
    50 % overlap; the estimate's power in each octave band vs ∫ Gd dn, within 10 %.

    Measured deviation for this seed: <= 4.6 % (the first two bands; the Hann main lobe
    moves power across the band edge of the steep n^-2 spectrum), <= 1.8 % elsewhere.
    """
    speed, duration = 20.0, 1000.0
    road = make_road("iso8608", {"road_class": "C", "speed": speed, "length": speed * duration}, seed=3)
    dx = 1.0 / (4 * 2.83)
    x = np.arange(2.0 * speed, duration * speed, dx)
    z = road(x / speed)[0]
    n, psd = signal.welch(z, fs=1.0 / dx, nperseg=int(round(1000.0 / dx)), detrend=False)
    dn = n[1] - n[0]
    for a, b in zip(OCTAVES[:-1], OCTAVES[1:]):
        sel = (n >= a) & (n < b)
        assert np.sum(psd[sel]) * dn == pytest.approx(_band_power(GD_C, a, b), rel=0.10)


def test_iso8608_spline_matches_the_ideal_cosine_sum():
    """The spline road vs Σ a_k cos(2π n_k v t + φ_k) and its exact derivatives, at 400
    random interior times: max error / RMS below 1e-7 (z), 1e-5 (ż), 2e-4 (z̈).
    Measured: 1.4e-8, 1.2e-6, 4.1e-5 (16 grid points per shortest wavelength, quintic)."""
    speed = 20.0
    road = make_road("iso8608", {"speed": speed}, seed=2)
    n, amp, phase = road.components()
    t = np.random.default_rng(0).uniform(2.0, 28.0, 400)
    w = 2 * np.pi * n * speed
    arg = np.outer(t, w) + phase
    ideal = (np.cos(arg) @ amp, -(np.sin(arg) * w) @ amp, -(np.cos(arg) * w**2) @ amp)
    for got, want, tol in zip(road(t), ideal, (1e-7, 1e-5, 2e-4)):
        assert np.max(np.abs(got - want)) <= tol * np.sqrt(np.mean(want**2))


# ---- registry ------------------------------------------------------------------

def test_kinds_register_in_the_package_import_order():
    assert list(ROAD_KINDS) == ["bump", "step", "three_bumps", "bang_bang", "pothole", "sine", "square",
                                "chirp", "csv", "iso8608"]
    assert all(cls.kind == kind for kind, cls in ROAD_KINDS.items())


def test_register_road_adds_a_kind_and_refuses_a_second_one():
    from dataclasses import dataclass

    from afc_mujoco.roads.base import _param

    @roads.register_road("test_ramp")
    @dataclass(frozen=True)
    class Ramp(roads.Road):
        """z = rate t, for the registry test."""

        rate: float = _param(0.01, "m/s", "slope")

        def _eval(self, t):
            return self.rate * t, np.full_like(t, self.rate), np.zeros_like(t)

    try:
        road = make_road("test_ramp", {"rate": 0.02})
        assert road.kind == "test_ramp" and road(np.array([2.0]))[0][0] == 0.04
        with pytest.raises(RoadError, match="rate"):
            make_road("test_ramp", {"rate": "steep"})
        with pytest.raises(ValueError, match="registered twice"):
            roads.register_road("test_ramp")(Ramp)
    finally:
        del ROAD_KINDS["test_ramp"]
