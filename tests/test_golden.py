"""Golden records: the results of the library do not move (refactors change no number).

The reference data were written by ``tests/golden/regenerate.py`` (its
docstring gives the command).  Each column must match to 1e-12 of its RMS:
the runs are deterministic, so only a change of the computation itself, not
round-off between machines of one architecture, can move them by more.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from golden_cases import CASES, run_case

GOLDEN = np.load(Path(__file__).parent / "golden" / "records.npz")


@pytest.mark.parametrize("name", sorted(CASES))
def test_results_match_the_golden_record(name):
    stored = {key.split("/", 1)[1]: GOLDEN[key] for key in GOLDEN.files if key.startswith(name + "/")}
    current = run_case(name)
    # Columns added since the records were written (each new, none moved): the fixed-frame ring acceleration.
    added = {"ring_acc_fixed_x", "ring_acc_fixed_y"} if "signal" in stored else set()
    assert set(current) == set(stored) | added
    for column, reference in stored.items():
        value = current[column]
        assert value.shape == reference.shape, column
        scale = np.sqrt(np.mean(reference**2)) or 1.0
        error = np.max(np.abs(value - reference)) / scale
        assert error <= 1e-12, f"{name}/{column}: {error:.3g} of RMS"
