"""The paper's claims tested over a reproduction's runs (warp_animats.experiments.verdicts)."""

import json
from pathlib import Path

import pytest

from warp_animats.experiments import verdicts


def frog_run(seed: int, ranges: dict, *, fold_depth: float = 0.1) -> dict:
    """A frog run entry of a reproduction with the measures its verdicts read."""
    joints = {j: {"range_fraction": f} for j, f in ranges.items()}
    frog = {"joints": joints, "fold_depth": fold_depth, "alignment_per_stroke_deg": 30.0, "strokes": 5.0}
    return {"seed": seed, "measures": {"frog": frog, "swim": {"final_distance": 0.1, "start_distance": 1.0}}}


def test_the_frog_joint_range_verdict_counts_seeds_whose_every_joint_sweeps_half_its_range():
    wide = {"hip_l": 0.9, "knee_l": 0.8, "ankle_l": 1.0, "toe_l": 0.5}
    narrow_knee = wide | {"knee_l": 0.2}
    runs = {"frog": [frog_run(0, wide), frog_run(1, narrow_knee), frog_run(2, narrow_knee | {"hip_l": 0.1})]}
    v = verdicts.verdicts(runs, {})
    r = v["frog_joint_range"]
    # seed 0's smallest joint is the toe at exactly the bar (>= passes); seeds 1 and 2 fall short at knee and hip
    assert r["per_seed"]["0"] == {"smallest_joint": "toe_l", "range_fraction": 0.5}
    assert [r["per_seed"][s]["smallest_joint"] for s in ("1", "2")] == ["knee_l", "hip_l"]
    assert (r["seeds_meeting"], r["seeds"], r["verdict"]) == (1, 3, "partly")
    # the knee criterion of claim 2 reads the same runs: only seed 0 has a knee at half its range
    assert v["claim2"]["counts"]["large_knee_motion"] == 1
    runs["frog"][1] = frog_run(1, wide)
    assert verdicts.verdicts(runs, {})["frog_joint_range"]["verdict"] == "holds"
    runs = {"frog": [frog_run(0, narrow_knee)]}
    assert verdicts.verdicts(runs, {})["frog_joint_range"]["verdict"] == "does not hold"


DOCS = Path(__file__).resolve().parent.parent / "docs" / "experiments"


def close(a, b, path=""):
    """``a`` equals ``b``, floats to 1e-12 relative (the p-values of scipy.stats against 0.2.1's hand-counted ones)."""
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            close(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert a == pytest.approx(b, rel=1e-12, nan_ok=True), path
    else:
        assert a == b, path


@pytest.mark.parametrize("folder", ["", "scenestep20", "muscles-pop60"])
def test_the_verdicts_of_a_committed_report_recompute_from_its_runs_and_baselines(folder):
    results = json.loads((DOCS / folder / "results.json").read_text())
    # JSON keeps no tuples and writes NaN as null: compare through the same round trip
    again = json.loads(json.dumps(verdicts.verdicts(results["runs"], results["baselines"])))
    close(again, results["verdicts"])


def test_the_knee_is_the_second_leg_joint():
    assert verdicts.knee_of({"hip": {"r": 1}, "knee": {"r": 2}, "ankle": {"r": 3}}) == {"r": 2}
    assert verdicts.knee_of({"only": {"r": 4}}) == {"r": 4}
    assert verdicts.majority_verdict(3, 5) == "holds"
    assert verdicts.majority_verdict(1, 5) == "partly"
    assert verdicts.majority_verdict(0, 5) == "does not hold"
