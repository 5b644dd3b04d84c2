"""Three independent masters on the same FMUs: fmpy (Gauss-Seidel), libcosim and fmpy's SSP runner (Jacobi)."""

from __future__ import annotations

import gc
import zipfile
from xml.etree import ElementTree as ET

import libcosimpy  # noqa: F401  a test dependency (the [test] extra): missing must fail, not skip
import numpy as np
import pytest

import planetfmu as pf
from planetfmu.config import GearSet
from planetfmu.errors import FmuError, InputError
from planetfmu.masters import MASTERS, cosimulate
from planetfmu.masters.libcosim_master import iter_run as iter_libcosim
from planetfmu.masters.ssp_master import simulate_ssp_fmpy
from planetfmu.fmi.build import build_fmus
from planetfmu.runs.inputs import InputSchedule
from planetfmu.runs.batch import Record
from planetfmu.fmi.system_files import write_system_files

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


def assert_same_record(record, reference, first=0, tolerance=1e-9):
    """``record`` holds ``reference``'s samples from ``first`` on, column by column."""
    assert record.time.size == reference.time.size - first
    for name, column in reference.columns().items():
        assert rel_rms(record.columns()[name], column[first:]) < tolerance, name


@pytest.mark.parametrize("antialias", [False, True])
@pytest.mark.parametrize("coupling", ["paper", "per-planet"])
def test_ssp_master_gives_the_batch_record(fmu_dir, antialias, coupling):
    # Jacobi with zero initial connectors, aligned by the master: with the
    # acquisition delay every sample is there; without, sample 0 (the
    # initialised state) never reaches fmpy's table, so the record starts at t_1.
    options = dict(duration=0.004, antialias=antialias, coupling=coupling)
    record = cosimulate(GearSet(), master="ssp", fmu_dir=fmu_dir, chunk_samples=37, **options)
    reference = pf.simulate(GearSet(), **options)
    assert_same_record(record, reference, first=0 if antialias else 1)
    assert record.time[0] == (0.0 if antialias else STEP)


def test_ssp_master_sets_constant_inputs_and_refuses_a_schedule(fmu_dir):
    steady = InputSchedule.constant(190.0, 260.0)
    record = cosimulate(GearSet(), master="ssp", fmu_dir=fmu_dir, duration=0.004, inputs=steady)
    assert_same_record(record, pf.simulate(GearSet(), duration=0.004, inputs=steady))
    with pytest.raises(InputError, match="inputs must be constant for the ssp master"):
        cosimulate(GearSet(), master="ssp", fmu_dir=fmu_dir, duration=0.01, inputs=SCHEDULE)


def test_fmpy_ssp_runner_table_is_one_step_late_and_starts_on_zeros(fmu_dir, tmp_path):
    for name in ("PlanetaryGearbox.fmu", "RingSensor.fmu"):
        (tmp_path / name).write_bytes((fmu_dir / name).read_bytes())
    write_system_files(GearSet(), tmp_path, step_size=STEP, antialias=False)
    rows = simulate_ssp_fmpy(tmp_path / "PlanetaryChain_paper.ssp", duration=0.004, step_size=STEP)
    assert rows.size == 200
    reference = pf.simulate(GearSet(), duration=0.004, antialias=False)
    # Row j: the gearbox after the step ending at t_{j+1}; the sensor from the
    # gearbox outputs at t_j, row 0 from the zero initial connector values.
    assert rows["sensor.signal"][0] == 0.0
    assert rel_rms(rows["sensor.signal"][1:], reference.signal[1:]) < 1e-9
    assert rel_rms(rows["gearbox.ring_acc_y"][:-1], reference.ring_acc_y[1:]) < 1e-9


@pytest.mark.parametrize("master", MASTERS)
def test_masters_take_the_acquisition_delay_from_the_fmu(fmu_dir, master, monkeypatch):
    # The library's filter is made to claim another delay; the FMUs bundle their
    # own copy, so a master that asks its FMU still aligns its record exactly.
    from planetfmu.signals.acquisition import AntiAliasFilter

    reference = pf.simulate(GearSet(), duration=0.002)
    design = AntiAliasFilter.__post_init__

    def wrong_delay(self):
        design(self)
        object.__setattr__(self, "delay_samples", 5)

    monkeypatch.setattr(AntiAliasFilter, "__post_init__", wrong_delay)
    assert AntiAliasFilter(50e3).delay_samples == 5
    assert_same_record(cosimulate(GearSet(), master=master, fmu_dir=fmu_dir, duration=0.002), reference)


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
    # 20000 rad/s is past the stability limit: the gearbox refuses that step.
    bad = InputSchedule(np.array([0.0, 1e-3]), np.array([228.7, 20000.0]), np.array([150.0, 150.0]))
    # The FMU's own message, whatever the engine's wording of the limit.
    with pytest.raises(FmuError, match=r"discard\)\. PlanetaryGearbox at t = 0\.001 s: input_speed .*20000 rad/s"):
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


def _broken_copy(fmu, path, change):
    """A copy of ``fmu`` whose members go through ``change(name, data)`` (None drops the member)."""
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(path, "w") as target:
        for item in source.infolist():
            data = change(item.filename, source.read(item))
            if data is not None:
                target.writestr(item, data)
    return path


@pytest.mark.parametrize(
    "change, message",
    [
        # No shared library: FMU2Slave cannot load it.
        (lambda name, data: None if name.startswith("binaries/") else data, "cannot load the FMU's shared library"),
        # A corrupt build-time config: the slave's constructor raises, fmi2Instantiate returns NULL.
        (lambda name, data: b"{not json" if name.endswith("planetfmu_config.json") else data, "fmi2Instantiate failed"),
    ],
    ids=["no-binary", "failing-instantiate"],
)
def test_a_failed_instantiation_leaves_no_folder_and_no_log_route(fmu_dir, tmp_path, monkeypatch, change, message):
    import tempfile

    from planetfmu.masters import fmu_instance

    broken = _broken_copy(fmu_dir / "PlanetaryGearbox.fmu", tmp_path / "broken.fmu", change)
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))  # where the instance extracts the FMU
    routes = set(fmu_instance._LOGS)
    with pytest.raises(FmuError, match=message):
        fmu_instance.FmuInstance(broken, "gearbox")
    assert list(scratch.glob("planetfmu_fmu_*")) == []
    assert set(fmu_instance._LOGS) == routes


def test_a_failed_instantiation_reports_the_fmus_message(fmu_dir, tmp_path):
    from planetfmu.masters.fmu_instance import FmuInstance

    broken = _broken_copy(
        fmu_dir / "PlanetaryGearbox.fmu", tmp_path / "broken.fmu",
        lambda name, data: b"{not json" if name.endswith("planetfmu_config.json") else data,
    )
    with pytest.raises(FmuError, match="JSONDecodeError"):
        FmuInstance(broken, "gearbox")


@pytest.fixture
def libcosim_releases(monkeypatch):
    """Count the C objects libcosimpy frees (it frees them only in ``__del__``), with the cycle collector off."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver

    released = []
    for kind in (CosimExecution, CosimManipulator, CosimObserver):
        def counting(self, free=kind.__del__, name=kind.__name__):
            released.append(name)
            free(self)

        monkeypatch.setattr(kind, "__del__", counting)
    enabled = gc.isenabled()
    gc.disable()  # only an explicit release counts
    yield released
    if enabled:
        gc.enable()


def test_libcosim_releases_its_execution_when_the_run_ends(fmu_dir, libcosim_releases):
    chunks = iter_libcosim(GearSet(), fmu_dir=fmu_dir, duration=0.002, chunk_samples=40)
    next(chunks)
    assert libcosim_releases == []
    chunks.close()  # abandoned after one chunk
    assert sorted(libcosim_releases) == ["CosimExecution", "CosimManipulator", "CosimObserver"]
    libcosim_releases.clear()
    Record.concatenate(list(iter_libcosim(GearSet(), fmu_dir=fmu_dir, duration=0.002)))
    assert sorted(libcosim_releases) == ["CosimExecution", "CosimManipulator", "CosimObserver"]


def test_libcosim_releases_its_execution_when_a_step_fails(fmu_dir, libcosim_releases):
    bad = InputSchedule(np.array([0.0, 1e-3]), np.array([228.7, 20000.0]), np.array([150.0, 150.0]))
    with pytest.raises(FmuError, match="libcosim: the step") as failure:
        Record.concatenate(list(iter_libcosim(GearSet(), fmu_dir=fmu_dir, duration=0.004, inputs=bad)))
    # The traceback (held by ``failure``) keeps the generator's frame alive: the
    # execution must have been released before, not with that frame.
    assert failure.traceback
    assert sorted(libcosim_releases) == ["CosimExecution", "CosimManipulator", "CosimObserver"]
