"""Every script in examples/ runs to completion; the gait walk-through also on real gait files
whose markers and events are spelled in different ways (when the corpus is there)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.support.corpus import CORPUS

EXAMPLES = sorted((Path(__file__).resolve().parents[2] / "examples").glob("*.py"))
GAIT = Path(__file__).resolve().parents[2] / "examples" / "gait_walkthrough.py"

# file -> how its heels and events are named (what the walk-through must recognise)
GAIT_FILES = {
    "cgm2-uploader/ClinicalGaitExample/with_events/Gait - CGM2 1.c3d": "LHEE; Foot Strike / Left",
    "anybody/ADL_Gait/2014001_C1_01.c3d": "L_FCC; Foot Strike1, Foot Strike2 / Left",
    "ezc3d/Qualisys.c3d": "L_FCC; LHS, RHS with no context",
    "c3d.org/sample04/sub_labels.c3d": "Matt:LHEE; Foot Strike / Left",
}


def _in(folder: Path) -> dict[str, str]:
    """The environment with TMPDIR in pytest's folder: the examples leave their outputs in a new
    temporary folder for the reader to look at, which pytest removes in its turn."""
    return dict(os.environ, TMPDIR=str(folder))


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_runs(script: Path, tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=300, env=_in(tmp_path)
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip()


@pytest.mark.parametrize("name", sorted(GAIT_FILES), ids=[GAIT_FILES[n] for n in sorted(GAIT_FILES)])
def test_gait_walkthrough_on_real_files(name: str, tmp_path: Path) -> None:
    path = CORPUS / name
    if not path.is_file():
        pytest.skip(f"corpus not found at {CORPUS}")
    result = subprocess.run(
        [sys.executable, str(GAIT), str(path)], capture_output=True, text=True, timeout=300, env=_in(tmp_path)
    )
    assert result.returncode == 0, result.stderr
    # every step found what it needs: heel markers, cycles, plates
    assert " lacks, for some steps" not in result.stdout, result.stdout
    assert "gait cycles:" in result.stdout and "peak vertical force per plate" in result.stdout
