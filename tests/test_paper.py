"""The library-level paper reproduction writes every promised artefact."""

from __future__ import annotations

import csv

import pytest

from planetfmu.reports.paper import run_paper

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
]


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    return out, run_paper(out, progress=False, revolutions=4)


def test_figures_and_report_exist(paper_run):
    out, result = paper_run
    for name in FIGURES:
        path = out / name
        assert path.exists() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    report = (out / "report.md").read_text()
    assert "Table 3" in report and "per-planet" in report


def test_table3_rows_match_the_paper(paper_run):
    out, _ = paper_run
    with open(out / "table3.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    listed = {round(float(r["paper_frequency_hz"])) for r in rows if r["paper_frequency_hz"]}
    # The paper's Table 3: 2000 and 3000 Hz with +/-4, 8, 12 f_c.
    assert listed == {2000, 2043, 1957, 2086, 1914, 2129, 1871, 3000, 3043, 2957, 3086, 2914, 3129, 2871}
    for row in rows:
        if row["paper_frequency_hz"]:
            assert float(row["simulated_frequency_hz"]) == pytest.approx(float(row["paper_frequency_hz"]), abs=1.0)
            if float(row["paper_frequency_hz"]) > 2500:
                # The 3000 Hz family is present in the paper coupling (within 60 dB).
                assert float(row["paper_coupling_level_db"]) > -60, row
