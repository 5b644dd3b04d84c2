"""Record files: CSV and NPZ written by the CLI read back as the library's record; no partial files."""

from __future__ import annotations

import io
import json
import re

import numpy as np
import pytest

import planetfmu
from planetfmu.cli import main
from planetfmu.config import gearset_from_dict, gearset_to_dict, load_config
from planetfmu.errors import InputError
from planetfmu.runs.batch import iter_simulation, simulate
from planetfmu.runs.csv_io import format_rows
from planetfmu.runs.record_io import column_unit, read_record, write_record

REVOLUTIONS = 1


def run(capsys, *argv):
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture(scope="module")
def library_record():
    return simulate(load_config(None), revolutions=REVOLUTIONS)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """The same short run written by ``planetfmu simulate`` as .csv and as .npz."""
    folder = tmp_path_factory.mktemp("records")
    paths = {fmt: folder / f"run.{fmt}" for fmt in ("csv", "npz")}
    for path in paths.values():
        assert main(["simulate", "--revolutions", str(REVOLUTIONS), "--out", str(path)]) == 0
    return paths


def test_csv_round_trip_equals_library_record(written, library_record):
    record = read_record(written["csv"])
    expected = library_record.columns()
    assert record.metadata is None and list(record.columns) == list(expected)
    for name, values in expected.items():
        np.testing.assert_allclose(record.columns[name], values, rtol=1e-14, atol=0, err_msg=name)


def test_csv_text_is_what_savetxt_writes(written, library_record):
    """The faster formatter changes nothing: header, then np.savetxt's '%.15g' rows, byte for byte."""
    columns = library_record.columns()
    text = io.StringIO()
    np.savetxt(text, np.column_stack(list(columns.values())), fmt="%.15g", delimiter=",")
    assert written["csv"].read_text(encoding="utf-8") == ",".join(columns) + "\n" + text.getvalue()


def test_format_rows_matches_savetxt_on_special_values():
    table = np.array([[0.0, -0.0, np.inf, -np.inf, np.nan], [1e300, 5e-324, -1.0 / 3.0, 123456789012345678.0, 2.0]])
    text = io.StringIO()
    np.savetxt(text, table, fmt="%.15g", delimiter=",")
    assert format_rows(table) == text.getvalue()


def test_npz_round_trip_is_bit_for_bit(written, library_record):
    record = read_record(written["npz"])
    expected = library_record.columns()
    assert list(record.columns) == list(expected)
    for name, values in expected.items():
        assert record.columns[name].dtype == np.float64
        assert record.columns[name].tobytes() == np.ascontiguousarray(values, dtype=np.float64).tobytes(), name
    with np.load(written["npz"], allow_pickle=False) as plain:  # a plain numpy reader sees the same arrays
        assert np.array_equal(plain["signal"], expected["signal"])


def test_npz_metadata_complete_and_parseable(written, library_record):
    with np.load(written["npz"], allow_pickle=False) as archive:
        metadata = json.loads(str(archive["metadata"][()]))
    assert metadata == read_record(written["npz"]).metadata
    gearset = load_config(None)
    assert metadata["planetfmu_version"] == planetfmu.__version__
    assert metadata["gearset"] == gearset_to_dict(gearset)
    assert gearset_to_dict(gearset_from_dict(metadata["gearset"])) == metadata["gearset"]
    assert metadata["sample_rate_hz"] == 50000.0
    assert metadata["coupling"] == "paper" and metadata["antialias"] is True
    assert metadata["requested_revolutions"] == REVOLUTIONS and metadata["requested_duration_s"] is None
    assert metadata["runner"] == "library" and metadata["input_file"] is None
    assert metadata["frame_size"] == 1 and metadata["communication_step_s"] is None
    n = library_record.time.size
    assert metadata["samples"] == n and metadata["duration_s"] == pytest.approx(n / 50000.0, rel=1e-15)
    assert metadata["columns"] == list(library_record.columns())
    assert metadata["units"] == {name: column_unit(name) for name in metadata["columns"]}
    assert metadata["units"]["time"] == "s" and metadata["units"]["mf_1"] == "1/m" and "" not in metadata["units"].values()


def test_npz_metadata_of_a_duration_run(capsys, tmp_path):
    out = tmp_path / "short.npz"
    code, _, _ = run(capsys, "simulate", "--duration", "0.01", "--coupling", "per-planet", "--no-antialias", "--out", str(out))
    metadata = read_record(out).metadata
    assert code == 0 and metadata["requested_duration_s"] == 0.01 and metadata["requested_revolutions"] is None
    assert metadata["coupling"] == "per-planet" and metadata["antialias"] is False and metadata["samples"] == 500


def interrupted(error: BaseException, good_chunks: int = 2):
    """Chunks of a real run that stop with ``error`` after ``good_chunks``."""
    chunks = iter_simulation(load_config(None), duration=0.5, chunk_samples=2048)
    for _ in range(good_chunks):
        yield next(chunks)
    raise error


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
@pytest.mark.parametrize("error", [RuntimeError("the run failed"), KeyboardInterrupt()])
def test_interrupted_run_leaves_no_file(tmp_path, suffix, error):
    path = tmp_path / f"run{suffix}"
    with pytest.raises(type(error)):
        write_record(path, interrupted(error), {"sample_rate_hz": 50000.0})
    assert list(tmp_path.iterdir()) == []  # neither the target nor a temporary file or folder


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_interrupted_run_keeps_an_older_file(tmp_path, suffix):
    path = tmp_path / f"run{suffix}"
    path.write_bytes(b"older record")
    with pytest.raises(KeyboardInterrupt):
        write_record(path, interrupted(KeyboardInterrupt()), {"sample_rate_hz": 50000.0})
    assert path.read_bytes() == b"older record" and list(tmp_path.iterdir()) == [path]


def test_interrupted_cli_run_exits_130_without_file(capsys, tmp_path, monkeypatch):
    import planetfmu.runs.batch as batch

    monkeypatch.setattr(batch, "iter_simulation", lambda *a, **k: interrupted(KeyboardInterrupt()))
    code, _, err = run(capsys, "simulate", "--revolutions", "1", "--out", str(tmp_path / "x.npz"))
    assert code == 130 and err == "planetfmu: interrupted\n" and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["simulate", "cosim"])
def test_unknown_extension_exits_2_with_one_line(capsys, tmp_path, command):
    code, out, err = run(capsys, command, "--revolutions", "1", "--out", str(tmp_path / "x.txt"))
    assert code == 2 and out == "" and err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("planetfmu: error: --out ") and ".csv" in err and ".npz" in err
    assert list(tmp_path.iterdir()) == []


def test_sidebands_refuses_unknown_extension(capsys, tmp_path):
    code, _, err = run(capsys, "sidebands", str(tmp_path / "x.txt"))
    assert code == 2 and err.count("\n") == 1 and "record must name a .csv or .npz file" in err


def test_not_an_npz_record_is_refused(capsys, tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_text("time,signal\n0,1\n")
    code, _, err = run(capsys, "sidebands", str(bad))
    assert code == 2 and err.count("\n") == 1 and "is not a planetfmu .npz record" in err
    plain = tmp_path / "plain.npz"
    np.savez(plain, time=np.arange(3.0))
    with pytest.raises(InputError, match="holds no 'metadata'") as refused:
        read_record(plain)
    assert str(refused.value).count("is not a planetfmu .npz record") == 1  # said once, not wrapped twice
    bare = tmp_path / "bare.npz"  # one .npy array under an .npz name: np.load returns no archive
    with bare.open("wb") as handle:
        np.save(handle, np.arange(3.0))
    code, _, err = run(capsys, "sidebands", str(bare))
    assert code == 2 and err.count("\n") == 1 and "holds one array, not an archive" in err


def test_sidebands_on_npz_equals_sidebands_on_csv(capsys, tmp_path, written):
    outputs, tables = {}, {}
    for fmt, path in written.items():
        table = tmp_path / f"lines_{fmt}.csv"
        code, outputs[fmt], err = run(capsys, "sidebands", str(path), "--harmonics", "1,2", "--orders", "6", "--out", str(table))
        assert code == 0 and err == ""
        tables[fmt] = np.genfromtxt(table, delimiter=",", names=True, dtype=None, encoding="utf-8")
    # The .npz takes fs from its metadata, the CSV from its time column: the
    # same to round-off, which may flip the last printed digit of a frequency.
    def shape(text):
        return [re.sub(r"\d+\.\d+", "#", line) for line in text.splitlines()]

    assert shape(outputs["npz"]) == shape(outputs["csv"]) and "1*GMF" in outputs["npz"]
    assert outputs["npz"].splitlines()[0] == outputs["csv"].splitlines()[0]  # f_c, f_mesh, revolutions
    assert tables["npz"].dtype.names == tables["csv"].dtype.names
    for name in tables["csv"].dtype.names:
        a, b = tables["npz"][name], tables["csv"][name]
        if a.dtype.kind == "f":
            # The CSV's 15 digits perturb the weakest lines (~1e-8 of the strongest) at 1e-14 absolute.
            atol = 1e-6 if name == "level_db" else 1e-12 * np.abs(b).max()
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=atol, err_msg=name)
        else:
            assert (a == b).all(), name
