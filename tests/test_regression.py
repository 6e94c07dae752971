"""Regression on the seed figures' metrics against golden values.

The goldens (tests/golden/metrics.json) are regenerated on purpose only:
``python tests/golden/regenerate.py`` -- see its docstring.  Tolerance 1e-6
relative (1e-12 absolute): the same scenario and seed are bit-identical on one
machine; the margin only absorbs floating-point differences between platforms.
"""

import json
import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "golden"))
import regenerate  # noqa: E402

GOLDEN = json.loads(regenerate.GOLDEN.read_text())["cases"]


def test_golden_file_covers_every_case():
    assert set(GOLDEN) == set(regenerate.CASES)


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(regenerate.CASES))
def test_metrics_match_the_golden_values(case):
    got = regenerate.compute(case)
    want = GOLDEN[case]["runs"]
    assert set(got) == set(want)
    for run, metrics in want.items():
        for key, value in metrics.items():
            new = got[run][key]
            if value is None:
                assert new is None, (run, key, new)
            else:
                assert new is not None and math.isclose(new, value, rel_tol=1e-6, abs_tol=1e-12), \
                    (case, run, key, new, value)
