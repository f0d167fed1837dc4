"""Learning recovers the intent from noisy, fumbled demonstrations: a drop here is a bug.

A small slice of ``benchmarks/bench_generalization.py``: the paper's three tasks, three
demonstrations with 5 mm of position noise, one of them with a regrasp, three seeds of
eight test scenes each, scored scene-exact against the hand-written intent. With these
seeds the default rules get 24, 20 and 22 of 24 scenes exact; the paper's rules get none
(noise and the regrasp stop learning). The floors leave two scenes of room for another
CPU's last-bit differences, no more: a real regression fails.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

from bench_generalization import run  # noqa: E402
from scripted_demonstrator import Settings  # noqa: E402

NOISY_WITH_A_REGRASP = Settings(position_noise=0.005, regrasp=True)
SEEDS, SCENES = range(3), 8


@pytest.mark.parametrize("task, floor", [("stacking", 22), ("sorting", 18), ("serving", 20)])
def test_noisy_demonstrations_with_a_regrasp_still_teach_the_intent(task, floor):
    exact = [e for seed in SEEDS for e in run(task, "noisy", NOISY_WITH_A_REGRASP, seed, SCENES).exact]
    assert len(exact) == 24 and sum(exact) >= floor, f"{task}: {sum(exact)} of 24 scenes exact"
