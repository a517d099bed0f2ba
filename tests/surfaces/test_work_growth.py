"""Opening stays near-linear in the parameter section's size on files built to make it
quadratic: thousands of repeated point labels (made unique one by one), thousands of repeated
parameter names (looked up one by one); writing stays near-linear in the number of analog
subsamples (put in order by their labels).

The fuzz tests only cap each case's CPU time; here the work is measured as it grows.  A child
process opens (or writes) files with n and 4n repeats and reports the least CPU time of three
runs of each; linear work gives a ratio near 4 (less, for the fixed cost of an open), quadratic work
16.  The bound, 8, is halfway, so a loaded machine does not make the test fail: CPU time
(``time.process_time``) does not count the time other processes take.
"""

from __future__ import annotations

import json
import subprocess
import sys

RATIO_BOUND = 8.0  # between linear (4) and quadratic (16) growth of 4x the repeats

_MEASURE = """
import io, json, sys, time, warnings
import numpy as np
import c3dxr
from c3dxr._records.parameter import Group
from tests.support.synthetic import c3d_bytes, parameter

warnings.simplefilter("ignore")


def labels(n):  # n points all labelled "A" (LABELS, LABELS2, ...), one frame
    return c3d_bytes(np.zeros((1, n, 3)), point_labels=["A"] * n)


def names(n):  # a group of n parameters all named SAME
    return c3d_bytes(np.zeros((1, 2, 3)), records=[Group(9, "REPEATS"), *[parameter(9, "SAME", 1) for _ in range(n)]])


def subsamples(n):  # one frame of one channel sampled n times
    return c3d_bytes(np.zeros((1, 1, 3)), analogs=np.zeros((1, n, 1)))


def opening(data):
    return lambda: c3dxr.open_dataset(data, errors="ignore")


def writing(data):
    ds = c3dxr.open_dataset(data, errors="ignore").load()
    return lambda: c3dxr.to_c3d(ds, io.BytesIO())


def cost(run):
    run()
    best = float("inf")
    for _ in range(3):
        start = time.process_time()
        run()
        best = min(best, time.process_time() - start)
    return best


out = {}
for kind, make, n, task in (
    ("labels", labels, 5000, opening),
    ("names", names, 2000, opening),
    ("subsamples", subsamples, 2000, writing),
):
    out[kind] = [n, cost(task(make(n))), cost(task(make(4 * n)))]
print(json.dumps(out))
"""


def test_work_grows_linearly_with_repeats() -> None:
    child = subprocess.run([sys.executable, "-c", _MEASURE], capture_output=True, text=True, timeout=600)
    assert child.returncode == 0, child.stderr[-2000:]
    measured = json.loads(child.stdout)
    for kind, (n, small, large) in measured.items():
        print(f"{kind}: {n} repeats {small * 1e3:.1f} ms, {4 * n} repeats {large * 1e3:.1f} ms: x{large / small:.2f}")
        assert large / small < RATIO_BOUND, (kind, n, small, large)
