"""Three independent masters on the same FMUs: fmpy (Gauss-Seidel), libcosim and fmpy's SSP runner (Jacobi)."""

from __future__ import annotations

import zipfile
from xml.etree import ElementTree as ET

import numpy as np
import pytest

pytest.importorskip("libcosimpy")
from planetfmu.config import GearSet  # noqa: E402
from planetfmu.masters import cosimulate  # noqa: E402
from planetfmu.masters.libcosim_master import iter_run as iter_libcosim  # noqa: E402
from planetfmu.masters.ssp_master import simulate_ssp_fmpy  # noqa: E402
from planetfmu.fmi.build import build_fmus  # noqa: E402
from planetfmu.runs.inputs import InputSchedule  # noqa: E402
from planetfmu.runs.batch import Record  # noqa: E402
from planetfmu.fmi.system_files import write_system_files  # noqa: E402

STEP = 2e-5


def rel_rms(a, b):
    return float(np.sqrt(np.mean((np.asarray(a) - b) ** 2)) / np.sqrt(np.mean(np.asarray(b) ** 2)))


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("fmus")
    build_fmus(GearSet(), out)
    return out


SCHEDULE = InputSchedule(np.array([0.0, 0.003, 0.006]), np.array([228.7, 228.7, 190.0]), np.array([150.0, 260.0, 260.0]))


@pytest.mark.parametrize("antialias", [False, True])
@pytest.mark.parametrize("coupling", ["paper", "per-planet"])
def test_libcosim_agrees_with_the_fmpy_master(fmu_dir, antialias, coupling):
    # libcosim is Jacobi; iter_libcosim takes the sensor values one step later,
    # after which both masters give the same record (to 1e-9).
    options = dict(duration=0.01, antialias=antialias, coupling=coupling, inputs=SCHEDULE)
    fmpy_record = cosimulate(GearSet(), fmu_dir=fmu_dir, **options)
    libcosim = Record.concatenate(list(iter_libcosim(GearSet(), fmu_dir=fmu_dir, chunk_samples=137, **options)))
    for name, column in fmpy_record.columns().items():
        assert rel_rms(libcosim.columns()[name], column) < 1e-9, name


@pytest.mark.parametrize("antialias", [False, True])
@pytest.mark.parametrize("coupling", ["paper", "per-planet"])
def test_fmpy_ssp_runner_agrees(fmu_dir, tmp_path, antialias, coupling):
    for name in ("PlanetaryGearbox.fmu", "RingSensor.fmu"):
        (tmp_path / name).write_bytes((fmu_dir / name).read_bytes())
    write_system_files(GearSet(), tmp_path, step_size=STEP, antialias=antialias)
    rows = simulate_ssp_fmpy(tmp_path / f"PlanetaryChain_{coupling}.ssp", duration=0.004, step_size=STEP)
    assert rows.size == 200
    reference = cosimulate(GearSet(), fmu_dir=fmu_dir, duration=0.004, antialias=antialias, coupling=coupling)
    # Row k's sensor saw the gearbox outputs at t_k, which lag by D with antialias.
    delay = 17 if antialias else 0
    first = delay if antialias else 1  # row 0 sees the zero initial connector values
    signal = rows["sensor.signal"][first:]
    assert rel_rms(signal, reference.signal[first - delay : first - delay + signal.size]) < 1e-9
    mf = rows["sensor.mf_3"][first:]
    assert rel_rms(mf, reference.mf[first - delay : first - delay + mf.size, 2]) < 1e-9


def test_libcosim_runs_the_ssp_package(fmu_dir, tmp_path):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    for name in ("PlanetaryGearbox.fmu", "RingSensor.fmu"):
        (tmp_path / name).write_bytes((fmu_dir / name).read_bytes())
    write_system_files(GearSet(), tmp_path, step_size=STEP, antialias=False)
    execution = CosimExecution.from_ssp_file(str(tmp_path / "PlanetaryChain_paper.ssp"), step_size=int(round(STEP * 1e9)))
    sensor = next(i.index for i in execution.slave_infos() if i.name.decode() == "sensor")
    signal_ref = next(v.reference for v in execution.slave_variables(sensor) if v.name.decode() == "signal")
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    values = []
    for _ in range(101):
        execution.step()
        values.append(observer.last_real_values(sensor, [signal_ref])[0])
    reference = cosimulate(GearSet(), fmu_dir=fmu_dir, duration=101 * STEP, antialias=False)
    # Call j advances to t_j; the sensor then holds what it computed from the
    # gearbox outputs at t_{j-1} (Jacobi): the record's sample j-1.
    assert rel_rms(values, reference.signal[: len(values)]) < 1e-9


def test_system_files_are_well_formed(fmu_dir, tmp_path):
    from fmpy.ssp.ssd import read_ssd

    for name in ("PlanetaryGearbox.fmu", "RingSensor.fmu"):
        (tmp_path / name).write_bytes((fmu_dir / name).read_bytes())
    written = write_system_files(GearSet(), tmp_path)
    assert {p.name for p in written} == {
        "OspSystemStructure_paper.xml", "OspSystemStructure_per-planet.xml",
        "PlanetaryChain_paper.ssp", "PlanetaryChain_per-planet.ssp",
    }
    for coupling in ("paper", "per-planet"):
        ssd = read_ssd(str(tmp_path / f"PlanetaryChain_{coupling}.ssp"), validate=True)  # SSP 1.0 schema
        assert {c.name for c in ssd.system.elements} == {"gearbox", "sensor"}
        with zipfile.ZipFile(tmp_path / f"PlanetaryChain_{coupling}.ssp") as archive:
            assert {"SystemStructure.ssd", "resources/gearbox.ssv", "resources/sensor.ssv", "resources/PlanetaryGearbox.fmu",
                    "resources/RingSensor.fmu"} <= set(archive.namelist())
        osp = ET.parse(tmp_path / f"OspSystemStructure_{coupling}.xml").getroot()
        ns = {"osp": "http://opensimulationplatform.com/MSMI/OSPSystemStructure"}
        assert osp.find("osp:Algorithm", ns).text == "fixedStep"
        links = osp.findall("osp:Connections/osp:VariableConnection", ns)
        sources = {link.findall("osp:Variable", ns)[0].get("name") for link in links}
        assert sources == ({"carrier_angle", "ring_acc_y"} if coupling == "paper" else {"carrier_angle", "v_1", "v_2", "v_3", "v_4"})


def test_cli_master_choice_and_system_files(tmp_path, capsys):
    from planetfmu.cli import main

    fmus = tmp_path / "fmus"
    assert main(["build-fmus", "--out", str(fmus), "--system"]) == 0
    assert "PlanetaryChain_per-planet.ssp" in capsys.readouterr().out
    out = tmp_path / "lc.csv"
    assert main(["cosim", "--master", "libcosim", "--duration", "0.002", "--fmu-dir", str(fmus), "--out", str(out)]) == 0
    assert len(out.read_text().splitlines()) == 101


def test_libcosim_needs_a_whole_nanosecond_step(fmu_dir):
    from planetfmu.errors import InputError

    # 1/44100 s is 22675.7 ns: libcosim would cut it and every sample would drift.
    with pytest.raises(InputError, match="whole number of nanoseconds"):
        next(iter_libcosim(GearSet(), fmu_dir=fmu_dir, duration=0.01, sample_rate=44100.0))


def test_libcosim_applies_the_ssp_parameter_set(fmu_dir, tmp_path):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    for name in ("PlanetaryGearbox.fmu", "RingSensor.fmu"):
        (tmp_path / name).write_bytes((fmu_dir / name).read_bytes())
    write_system_files(GearSet(), tmp_path, step_size=STEP, antialias=True)
    execution = CosimExecution.from_ssp_file(str(tmp_path / "PlanetaryChain_paper.ssp"), step_size=20000)
    gearbox = next(i.index for i in execution.slave_infos() if i.name.decode() == "gearbox")
    delay_ref = next(v.reference for v in execution.slave_variables(gearbox) if v.name.decode() == "acquisition_delay_steps")
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    execution.step()
    assert observer.last_integer_values(gearbox, [delay_ref])[0] == 17  # the .ssv's antialias = true


def test_refused_steps_are_reported_with_the_fmu_message(fmu_dir):
    from planetfmu.errors import FmuError

    # 20000 rad/s is past the stability limit: the gearbox refuses that step.
    bad = InputSchedule(np.array([0.0, 1e-3]), np.array([228.7, 20000.0]), np.array([150.0, 150.0]))
    with pytest.raises(FmuError, match="input_speed must stay below"):
        cosimulate(GearSet(), fmu_dir=fmu_dir, duration=0.004, inputs=bad)
    with pytest.raises(FmuError, match="libcosim: the step from t = 0.001"):
        Record.concatenate(list(iter_libcosim(GearSet(), fmu_dir=fmu_dir, duration=0.004, inputs=bad)))


def test_libcosim_leaves_the_users_system_files_alone(fmu_dir, tmp_path):
    for name in ("PlanetaryGearbox.fmu", "RingSensor.fmu"):
        (tmp_path / name).write_bytes((fmu_dir / name).read_bytes())
    written = write_system_files(GearSet(), tmp_path, step_size=1e-4, antialias=False)
    before = {path: path.read_bytes() for path in written}
    Record.concatenate(list(iter_libcosim(GearSet(), fmu_dir=tmp_path, duration=0.002)))
    assert all(path.read_bytes() == content for path, content in before.items())
