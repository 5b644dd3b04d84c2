"""The library-level paper reproduction: every artefact, and the data each figure and table shows.

The figures are checked through the curves they plot (recorded by the call
that draws them), against Graja et al.'s equations and the kinematics of
Table 1; the Table 3 comparison through the line levels of the spectrum.
"""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from scipy.signal import find_peaks

from planetfmu.reports.paper import PAPER_TABLE3, run_paper
from planetfmu.signals.spectrum import sideband_lines

FIGURES = [
    "fig02_mesh_stiffness.png",
    "fig05_mf.png",
    "fig07_mf_carrier_radius.png",
    "fig09_mf_four_planets.png",
    "fig10_planet_contributions.png",
    "fig11_superposition.png",
    "fig12_signal.png",
    "fig14_spectrum.png",
    "fig15_zoom.png",
    "fig16_frames.png",
]
# 0.74 s.  The record holds 37200 samples, 0.39 short of 8 revolutions, so the
# spectrum analyses the 7 whole ones; its leakage floor is then -84 dB (with
# 4 requested, 3 analysed: -68 dB).
REVOLUTIONS = 8

# Graja et al., Table 1: tooth counts and the transducer's radii (m).
ZS, ZR, N = 39, 93, 4
R_RING, R_CARRIER = 0.186, 0.132


def eq2(theta):
    """Graja et al., eq. (2) as printed: MF = 1/sqrt(R_r^2 + R_c^2 - 2 R_r R_c sin(theta_c)) (1/m)."""
    return 1.0 / np.sqrt(R_RING**2 + R_CARRIER**2 - 2 * R_RING * R_CARRIER * np.sin(theta))


def summed_mf_coefficients(orders=12, samples=4096):
    """|c_m / c_0| of the sum of the N planets' eq. (2), a function of N*theta_c only (-), m = 0..orders."""
    theta = 2 * math.pi * np.arange(samples) / samples
    total = sum(eq2(theta + 2 * math.pi * i / N) for i in range(N))
    c = np.abs(np.fft.rfft(total))
    return c[: orders + 1] / c[0]


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    return out, run_paper(out, progress=False, revolutions=REVOLUTIONS)


@pytest.fixture(scope="module")
def table(paper_run):
    out, _ = paper_run
    with open(out / "table3.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    return {(int(r["harmonic"]), int(r["order"])): r for r in _with_orders(rows)}


def _with_orders(rows):
    """Add k and m to each CSV row, read from its label ('3*GMF + 4*fc')."""
    for row in rows:
        head, _, tail = row["label"].partition(" ")
        k = int(head.split("*")[0])
        m = 0 if not tail else int(tail.split()[1].split("*")[0]) * (1 if tail.split()[0] == "+" else -1)
        yield {**row, "harmonic": k, "order": m}


def test_every_artefact_is_written(paper_run):
    out, result = paper_run
    for name in FIGURES:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert [p.name for p in result["figures"]] == FIGURES
    report = (out / "report.md").read_text()
    for name in FIGURES:
        assert f"]({name})" in report, name  # every figure is linked from the report


def test_fig02_mesh_stiffness_is_the_square_wave_with_the_contact_ratio_duty(paper_run):
    # Graja et al., Fig. 2: stiffness_max while two tooth pairs are in contact,
    # the first (eps - 1) of each mesh cycle, stiffness_min for the rest.
    _, result = paper_run
    gearset = result["analysis"].gearset
    curves = result["plots"]["fig02_mesh_stiffness.png"].curves
    f_mesh = result["analysis"].kin.mesh_frequency_hz
    for name, mesh, documented in (("sun-planet 1", "sun_planet", 1.669), ("planet 1-ring", "ring_planet", 1.905)):
        spec, eps = getattr(gearset, mesh), gearset.contact_ratio(mesh)
        assert eps == pytest.approx(documented, abs=5e-4)  # docs/model.md, 'Gear set'
        curve = curves[name]
        assert curve.x[-1] == pytest.approx(3 / f_mesh)  # three mesh periods
        assert set(np.unique(curve.y)) == {spec.stiffness_min, spec.stiffness_max}, name
        # Planet 1's meshes start their cycle at t = 0 (offset 0).
        double = (f_mesh * curve.x) % 1.0 < eps - 1
        agree = np.mean((curve.y == spec.stiffness_max) == double)
        assert agree > 0.998, name  # all but the samples on a switching instant (1 in 1000)
        # The duty cycle itself: 3001 samples over 3 cycles resolve it to 1e-3.
        assert np.mean(curve.y == spec.stiffness_max) == pytest.approx(eps - 1, abs=2e-3), name


def test_fig02_planet_2_meshes_lead_by_zr_over_n_cycles(paper_run):
    # Parker & Lin 2004 mesh phasing: ring mesh 2 leads by Zr/N = 23.25 cycles,
    # sun mesh 2 lags by Zs/N = 9.75; both are a lead of 0.25 cycle (Zs + Zr = 132 = 33 N).
    _, result = paper_run
    gearset = result["analysis"].gearset
    curves = result["plots"]["fig02_mesh_stiffness.png"].curves
    lead = (ZR / N) % 1.0
    assert lead == pytest.approx((-ZS / N) % 1.0) == 0.25
    shift = round(lead * 1000)  # samples: 1000 per mesh cycle
    for first, second, mesh in (("sun-planet 1", "sun-planet 2", "sun_planet"),
                                ("planet 1-ring", "planet 2-ring", "ring_planet")):
        one, two = curves[first].y, curves[second].y
        assert np.mean(two[:-shift] == one[shift:]) > 0.995, second  # two(t) = one(t + T/4)
        # Unshifted, two square waves of duty d a quarter cycle apart differ
        # over 2*min(1/4, d, 1 - d) of the cycle: 0.5 (sun), 0.19 (ring).
        duty = gearset.contact_ratio(mesh) - 1
        assert np.mean(two != one) == pytest.approx(2 * min(lead, duty, 1 - duty), abs=3e-3), second


def test_fig05_is_eq2_with_the_papers_18_percent(paper_run):
    _, result = paper_run
    curve = result["plots"]["fig05_mf.png"].curves["planet 1"]
    theta = np.radians(curve.x)
    assert curve.x[0] == 0 and curve.x[-1] == pytest.approx(360)
    assert curve.y == pytest.approx(eq2(theta), rel=1e-12)
    # Closest approach at theta_c = 90 deg (the transducer), farthest at 270 deg.
    assert curve.y[np.argmax(curve.y)] == pytest.approx(1 / (R_RING - R_CARRIER), rel=1e-12)
    assert curve.x[np.argmax(curve.y)] == pytest.approx(90)
    assert curve.x[np.argmin(curve.y)] == pytest.approx(270)
    share = curve.y.min() / curve.y.max()
    assert share == pytest.approx(0.170, abs=5e-4)  # (R_r - R_c)/(R_r + R_c) = 0.054/0.318
    assert share == pytest.approx(0.18, abs=0.011)  # Graja et al., section 3.1: "18 %"


def test_fig07_attenuations_of_table_2(paper_run):
    # Graja et al., Table 2 and Fig. 7: R_r fixed, R_c scaled by 1.0..1.3.
    _, result = paper_run
    curves = result["plots"]["fig07_mf_carrier_radius.png"].curves
    assert list(curves) == ["1.0 R_c", "1.1 R_c", "1.2 R_c", "1.3 R_c"]
    expected = {"1.0 R_c": 0.170, "1.1 R_c": 0.123, "1.2 R_c": 0.080, "1.3 R_c": 0.040}
    for key, curve in curves.items():
        rc = float(key.split()[0]) * R_CARRIER
        exact = 1 / np.sqrt(R_RING**2 + rc**2 - 2 * R_RING * rc * np.sin(np.radians(curve.x)))
        assert curve.y == pytest.approx(exact / exact.max(), rel=1e-12), key
        assert curve.y.max() == 1.0
        assert curve.y.min() == pytest.approx((R_RING - rc) / (R_RING + rc), rel=1e-6), key
        assert curve.y.min() == pytest.approx(expected[key], abs=5e-4), key
    # The flatness decreases with R_c, as the paper notes; its "7 %" for the
    # black curve is not what eq. (2) gives (README, 'Findings').
    assert curves["1.3 R_c"].y.min() < 0.05


def test_fig09_planets_are_eq2_shifted_by_a_quarter_revolution(paper_run):
    _, result = paper_run
    curves = result["plots"]["fig09_mf_four_planets.png"].curves
    assert list(curves) == [f"planet {i}" for i in range(1, N + 1)]
    for i, curve in enumerate(curves.values()):
        psi = 2 * math.pi * i / N  # planet i + 1 at psi_i (planet 1 at 0)
        assert curve.y == pytest.approx(eq2(np.radians(curve.x) + psi), rel=1e-12)
        # Each planet passes the transducer (90 deg) once per revolution.
        assert curve.x[np.argmax(curve.y)] % 360 == pytest.approx((90 - 90 * i) % 360)


def test_fig10_to_12_contributions_sum_to_the_signal(paper_run):
    # Graja et al., Figs. 10-12 and eq. (3): each planet contributes
    # (R_r - R_c) MF_i V_i; the transducer records their sum.
    _, result = paper_run
    plots = result["plots"]
    fig10, fig11 = plots["fig10_planet_contributions.png"].curves, plots["fig11_superposition.png"].curves
    signal = plots["fig12_signal.png"].curves["signal"]
    f_c = result["analysis"].kin.carrier_frequency_hz
    assert signal.x[-1] < 1 / f_c <= signal.x[-1] + 2 / 50e3  # one carrier revolution
    angle = result["records"]["paper"].carrier_angle[: signal.x.size]
    total = np.zeros_like(signal.y)
    for i in range(N):
        v, mf = fig10[f"V, planet {i + 1}"].y, fig10[f"MF, planet {i + 1}"].y
        part = fig10[f"contribution, planet {i + 1}"].y
        assert mf == pytest.approx(eq2(angle + 2 * math.pi * i / N), rel=1e-12)
        assert np.array_equal(v, fig10["V, planet 1"].y)  # paper coupling: one ring signal for all
        assert part == pytest.approx((R_RING - R_CARRIER) * mf * v, rel=1e-12, abs=1e-12)
        assert np.array_equal(fig11[f"planet {i + 1} alone"].y, part)
        total += part
    scale = np.max(np.abs(signal.y))
    assert np.max(np.abs(total - signal.y)) < 1e-12 * scale


def _peaks(curve, floor):
    """Indices of the local maxima of ``curve`` above ``floor`` times its maximum."""
    index, _ = find_peaks(curve.y, height=floor * curve.y.max())
    return index


def test_fig14_peaks_are_lines_of_odd_mesh_harmonics_and_n_fc_sidebands(paper_run):
    # Parker (2000): for Zs = 39, N = 4 only odd mesh harmonics excite
    # translational modes, the only ones that move the ring; the paper coupling
    # keeps sidebands m*f_c with m a multiple of N.  Every peak down to 60 dB
    # below the strongest is such a line, at the amplitude the spectrum module gives it.
    _, result = paper_run
    analysis = result["analysis"]
    curve = result["plots"]["fig14_spectrum.png"].curves["paper coupling"]
    f_c, spectrum = analysis.kin.carrier_frequency_hz, analysis.spectra["paper"]
    peaks = _peaks(curve, 1e-3)
    assert len(peaks) > 40
    lines = {(l.harmonic, l.order): l for l in sideband_lines(
        spectrum, mesh_frequency=ZR * f_c, carrier_frequency=f_c, ring_teeth=ZR, planets=N,
        harmonics=range(1, 26), orders=12)}
    for i in peaks:
        order = round(curve.x[i] / f_c)  # in carrier orders: k*Zr + m
        k = round(order / ZR)
        m = order - k * ZR
        assert k % 2 == 1 and m % N == 0 and abs(m) <= 12, f"peak at {curve.x[i]:.2f} Hz"
        line = lines[k, m]
        assert abs(curve.x[i] - line.frequency_hz) < spectrum.resolution, line.label
        assert curve.y[i] == line.amplitude, line.label


def test_fig15_zoom_shows_table_3s_3000_hz_family(paper_run):
    _, result = paper_run
    analysis = result["analysis"]
    plot = result["plots"]["fig15_zoom.png"]
    f_c = analysis.kin.carrier_frequency_hz
    assert sorted(plot.markers["paper's Table 3"]) == sorted(set(PAPER_TABLE3.values()))
    for coupling in ("paper", "per-planet"):
        curve, spectrum = plot.curves[f"{coupling} coupling"], analysis.spectra[coupling]
        assert curve.x.min() >= 1800 and curve.x.max() <= 3500
        for i in _peaks(curve, 1e-3):
            order = round(curve.x[i] / f_c)  # k*Zr + m carrier orders
            k = round(order / ZR)
            m = order - k * ZR
            assert abs(curve.x[i] - order * f_c) < spectrum.resolution  # a line k*f_mesh + m*f_c ...
            # ... that the coupling's rule allows: m multiple of N (paper), or
            # k*Zr + m multiple of N (per-planet; McFadden & Smith 1985).
            allowed = m % N == 0 if coupling == "paper" else order % N == 0
            assert allowed, f"{coupling}: peak at {curve.x[i]:.2f} Hz, k = {k}, m = {m}"
            assert curve.y[i] == spectrum.amplitude_at(order * f_c)
    # The paper coupling's peaks are exactly Table 3's H2 family,
    # 3000 +/- 4, 8, 12 f_c; nothing of the 2000 Hz family (Parker 2000).
    curve = plot.curves["paper coupling"]
    shown = np.sort(curve.x[_peaks(curve, 1e-3)])
    assert shown == pytest.approx(sorted(f for (k, _), f in PAPER_TABLE3.items() if k == 3), abs=1.0)


def test_table3_levels_of_the_paper_coupling(table):
    # Graja et al., Table 3, 3000 Hz family: the modulation by the N planet
    # passes puts lines at +/-4, 8, 12 f_c, strongest at +/-4 and weaker with |m|.
    level = {m: float(table[3, m]["paper_coupling_level_db"]) for m in range(-12, 13)}
    assert level[0] == 0.0  # the 3000 Hz line is the strongest line of harmonics 1-3
    sidebands = [m for m in level if m]
    assert sorted(sidebands, key=lambda m: -level[m])[:2] in ([4, -4], [-4, 4])
    for m in (4, 8):
        for sign in (1, -1):
            assert level[0] > level[sign * m] > level[sign * (m + 4)] > -60, m
    assert level[4] == pytest.approx(level[-4], abs=0.05)  # symmetric (amplitude modulation)
    # Quantitatively: in the paper coupling eq. (3) is the ring's mesh-periodic
    # vibration times the summed MFs, so the sideband at m*f_c over the mesh
    # line is |c_m/c_0| of the summed eq. (2) (McFadden & Smith 1985):
    # -22.0, -36.6, -50.2 dB.  0.05 dB covers the spectrum's leakage (measured 0.002 dB).
    c = summed_mf_coefficients()
    for m in (4, 8, 12):
        for sign in (1, -1):
            assert level[sign * m] == pytest.approx(20 * math.log10(c[m]), abs=0.05), sign * m
    # Forbidden by the selection rule (m not a multiple of N): at the spectrum's
    # leakage floor, far below the weakest allowed line (-50 dB).
    forbidden = max(level[m] for m in level if m % N)
    assert forbidden < -70
    # Graja et al., Table 3 lists the 2000 Hz family too; here it is absent
    # (README, 'Findings'): every line around 2000 Hz is below -120 dB.
    assert max(float(table[2, m]["paper_coupling_level_db"]) for m in range(-12, 13)) < -120


def _dft_amplitude(signal, count, bin_index):
    """Amplitude of bin ``bin_index`` of the periodic-Hann-windowed first ``count`` samples, by the DFT's definition."""
    n = np.arange(count)
    window = 0.5 - 0.5 * np.cos(2 * math.pi * n / count)
    phase = 2 * math.pi * ((bin_index * n) % count) / count  # exact integer reduction keeps the phase to 1e-16
    return 2 * abs(np.sum(signal[:count] * window * np.exp(-1j * phase))) / window.sum()


def test_table3_values_are_the_spectrum_amplitudes(paper_run, table):
    out, result = paper_run
    analysis = result["analysis"]
    f_c = analysis.kin.carrier_frequency_hz
    report = (out / "report.md").read_text()
    revolutions = analysis.spectra["paper"].revolutions  # the whole revolutions the record holds
    assert revolutions in (REVOLUTIONS - 1, REVOLUTIONS)
    count = int(round(revolutions * 50e3 / f_c))  # to the nearest sample
    for (k, m), f in sorted(PAPER_TABLE3.items()):
        row = table[k, m]
        line = (k * ZR + m) * f_c
        assert float(row["paper_frequency_hz"]) == f
        assert float(row["simulated_frequency_hz"]) == pytest.approx(line, abs=1e-3)
        assert float(row["simulated_frequency_hz"]) == pytest.approx(f, abs=1.0)  # the paper rounds to 1 Hz
        # Over whole revolutions every line falls on a bin, to the rounding of
        # the record to whole samples (0.34 of 32550.34: 0.013 bin at 1871 Hz).
        bin_index = round(line * count / 50e3)
        assert abs(line * count / 50e3 - bin_index) < 0.05
        for coupling, column in (("paper", "paper_coupling_amplitude"), ("per-planet", "per_planet_amplitude")):
            exact = _dft_amplitude(result["records"][coupling].signal, count, bin_index)
            # FFT against a direct sum: round-off only, ~1e-13 of the 27 m/s^2
            # 3000 Hz line; 1e-11 m/s^2 still resolves the 1e-8 m/s^2 lines at 2000 Hz.
            assert float(row[column]) == pytest.approx(exact, rel=1e-9, abs=1e-11), (row["label"], coupling)
        # The report's markdown table shows the same values (3 significant digits).
        cells = next(line for line in report.splitlines() if line.startswith(f"| {f} | {row['label']} |"))
        shown = [c.strip() for c in cells.strip("|").split("|")]
        assert float(shown[3]) == pytest.approx(float(row["paper_coupling_amplitude"]), rel=6e-3)
        assert float(shown[4]) == pytest.approx(float(row["paper_coupling_level_db"]), abs=0.051)


def test_fig16_shows_the_one_sided_ring_shift_and_the_two_frames_of_the_signal(paper_run):
    # Ring: Parker's whirl rule moves l = 1 (backward) to f - f_c and l = 3 (forward) to f + f_c with
    # ((f +/- f_c)/f)^2 (docs/model.md, 'Fixed-frame acceleration').  Signal (paper coupling): the sum over
    # planets keeps the orders m = 0 mod N in both frames, and the mesh line falls to b_1 sin(alpha) / b_0
    # of eq. (2)'s Fourier coefficients (docs/model.md, 'Sensor'; tests/test_sensor_frame.py).
    _, result = paper_run
    plot = result["plots"]["fig16_frames.png"]
    analysis = result["analysis"]
    fc, f_mesh = analysis.kin.carrier_frequency_hz, analysis.kin.mesh_frequency_hz

    def at(curve, frequency):
        return float(curve.y[np.argmin(np.abs(curve.x - frequency))])

    theta = 2 * math.pi * np.arange(4096) / 4096
    b = np.abs(np.fft.rfft(eq2(theta + math.pi / 2))) / 4096  # eq. (2) about the transducer
    for l, sign in ((1, -1), (3, 1)):
        f = l * f_mesh
        assert plot.markers[f"f - f_c, {l}"] == pytest.approx(f - fc) and plot.markers[f"f + f_c, {l}"] == pytest.approx(f + fc)
        carrier, fixed = plot.curves[f"ring carrier, {l}"], plot.curves[f"ring fixed, {l}"]
        assert at(fixed, f + sign * fc) / at(carrier, f) == pytest.approx(((f + sign * fc) / f) ** 2, rel=2e-3)
        assert at(fixed, f) < 1e-3 * at(carrier, f) and at(fixed, f - sign * fc) < 1e-3 * at(carrier, f)
        carrier, fixed = plot.curves[f"signal carrier, {l}"], plot.curves[f"signal fixed, {l}"]
        assert at(fixed, f) / at(carrier, f) == pytest.approx(b[1] * math.sin(math.radians(20)) / b[0], rel=2e-3)
        for m in (-1, 1):
            assert at(fixed, f + m * fc) < 1e-4 * at(fixed, f)  # the sides cancel in the planets' sum
        assert at(fixed, f + 4 * fc) > 0.3 * at(carrier, f + 4 * fc)  # the planet-pass sidebands stay
