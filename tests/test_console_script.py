"""The installed ``planetfmu`` console script (pyproject's [project.scripts]) run as a user runs it.

tests/test_cli.py calls :func:`planetfmu.cli.main` in-process; these tests run
the entry point the installation wrote next to the interpreter, so a broken
script, entry-point name or exit-status plumbing (``main_exit``) shows here.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(sys.executable).parent / ("planetfmu.exe" if sys.platform == "win32" else "planetfmu")


def planetfmu(*args, cwd=None) -> subprocess.CompletedProcess:
    assert SCRIPT.exists(), f"{SCRIPT} is missing: install the package (make test does, pip install -e .)"
    return subprocess.run([str(SCRIPT), *args], capture_output=True, text=True, timeout=60, cwd=cwd)


def mesh_frequency_hz(sun_rpm: float, sun_teeth: int = 39, ring_teeth: int = 93) -> float:
    """Graja et al., section 6: f_c = f_s Zs/(Zs + Zr) with a fixed ring, GMF = Zr f_c (Hz)."""
    return ring_teeth * sun_teeth / (sun_teeth + ring_teeth) * sun_rpm / 60


def test_info_json_gives_the_papers_mesh_frequency(tmp_path):
    result = planetfmu("info", "--json", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    kin = json.loads(result.stdout)
    # Graja et al., Table 1: Zs = 39, Zr = 93, N = 4, 2183.6 rpm on the sun.
    assert mesh_frequency_hz(2183.6) == pytest.approx(999.99, abs=5e-3)
    assert kin["mesh_frequency_hz"] == pytest.approx(mesh_frequency_hz(2183.6), rel=1e-12)
    assert kin["mesh_frequency_hz"] == pytest.approx(999.99, abs=5e-3)
    assert kin["carrier_frequency_hz"] == pytest.approx(10.75, abs=5e-3)  # Graja et al., section 6
    assert kin["planet_pass_frequency_hz"] == pytest.approx(4 * kin["carrier_frequency_hz"], rel=1e-12)


def test_info_reads_a_config_file(tmp_path):
    config = tmp_path / "slow.toml"
    config.write_text("[operation]\ninput_speed_rpm = 1000.0\n")
    result = planetfmu("info", "--json", "--config", str(config))
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["mesh_frequency_hz"] == pytest.approx(mesh_frequency_hz(1000.0), rel=1e-12)


def _one_error_line(result: subprocess.CompletedProcess) -> str:
    assert result.returncode == 2, (result.returncode, result.stderr)
    assert result.stdout == ""
    assert "Traceback" not in result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("planetfmu: error: ")
    return lines[0]


def test_bad_option_exits_2_with_one_line(tmp_path):
    line = _one_error_line(planetfmu("info", "--no-such-option", cwd=tmp_path))
    assert "--no-such-option" in line


def test_invalid_gear_set_exits_2_with_one_line(tmp_path):
    # Zr must equal Zs + 2 Zp (39 + 2*27 = 93): the message names the key and the rule.
    config = tmp_path / "bad.toml"
    config.write_text("[gearset]\nring_teeth = 95\n")
    line = _one_error_line(planetfmu("info", "--config", str(config)))
    assert "ring_teeth" in line and "93" in line
