"""Regenerate the golden records that pin planetfmu's results.

Run from the repository root, only when a change of results is intended and
understood (say why in the commit message)::

    .venv/bin/python tests/golden/regenerate.py

It writes ``tests/golden/records.npz``: short library runs of the paper's
gear set (Table 1 with the documented defaults) for both sensor couplings,
anti-aliasing on and off, one run with a speed and torque schedule, and 60
communication steps of the streaming gearbox with and without acquisition.
``tests/test_golden.py`` holds every channel to 1e-12 of its RMS.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from golden_cases import CASES, run_case  # noqa: E402


def main() -> None:
    arrays = {}
    for name in CASES:
        for column, values in run_case(name).items():
            arrays[f"{name}/{column}"] = values
    out = HERE / "records.npz"
    np.savez_compressed(out, **arrays)
    print(f"wrote {len(arrays)} arrays of {len(CASES)} cases to {out}")


if __name__ == "__main__":
    main()
