"""Claim 1 pooled over the fish of several reports (warp_animats.experiments.pool, scripts/pool_claim1.py)."""

import json
from pathlib import Path

import pytest

from tests.test_experiments_stats import fish_run
from warp_animats.experiments import pool, stats


def fish_report(folder, version: str, amplitudes: dict, *, generations: int = 20, wave: float = 275.0):
    """A reproduce.py --docs folder holding fish runs with the given body amplitudes per experiment and seed."""
    budget = {"generations": generations, "subpop_size": 10, "trials": 10, "episode_seconds": 10.0}
    results = {
        "versions": {"warp_animats": version},
        "settings": {
            "scene_step": True,
            "heading_jitter_deg": 0.0,
            "muscle_genes": None,
            "device": "cpu",
            "budget": {"muscle_fish": budget, "direct_fish": budget},
        },
        "runs": {e: [fish_run(s, a) for s, a in by_seed.items()] for e, by_seed in amplitudes.items()},
        "baselines": {e: {"wave": {"best_fitness": wave}} for e in amplitudes},
    }
    folder.mkdir()
    (folder / "results.json").write_text(json.dumps(results))
    return folder


def test_pool_claim1_tests_claim1_over_the_runs_of_several_reports(tmp_path, capsys):
    a = fish_report(tmp_path / "a", "0.2.0", {"muscle_fish": {0: 30.0, 1: 20.0}, "direct_fish": {0: 10.0, 1: 10.0}})
    b = fish_report(tmp_path / "b", "0.2.1", {"muscle_fish": {0: 5.0, 1: 40.0}, "direct_fish": {0: 10.0, 1: 20.0}})
    out = pool.pool([a, b])
    r = out["claim1"]["ratios"]["body_amplitude_deg"]
    # seed 0 of a and seed 0 of b are two run pairs: ratios 3, 2, 0.5, 2
    assert r["per_seed"] == {f"{a}#0": 3.0, f"{a}#1": 2.0, f"{b}#0": 0.5, f"{b}#1": 2.0}
    assert (r["n"], r["above_1"], r["sign_test_p"]) == (4, 3, 5 / 16)
    assert out["amplitudes"]["muscle_fish"]["body_amplitude_deg"]["mean"] == 23.75
    assert [row["version"] for row in out["reports"]] == ["0.2.0", "0.2.1"]
    # with two reports each one's runs against the other's: one two-sided p per fish and amplitude, the same both ways
    agree = out["agreement"]
    expected = 2 * min(stats.rank_sum_p([30.0, 20.0], [5.0, 40.0]), stats.rank_sum_p([5.0, 40.0], [30.0, 20.0]))
    assert agree[str(a)]["muscle_fish"]["body_amplitude_deg"] == agree[str(b)]["muscle_fish"]["body_amplitude_deg"]
    assert agree[str(a)]["muscle_fish"]["body_amplitude_deg"] == min(1.0, expected)
    # one report alone is its own claim-1 table, with nothing to agree with
    alone = pool.pool([a])
    assert alone["agreement"] == {} and alone["claim1"]["ratios"]["body_amplitude_deg"]["n"] == 2
    # every run's amplitudes travel with the pool (the figure draws them), keyed like the ratios
    assert out["per_run"]["direct_fish"][f"{b}#1"]["body_amplitude_deg"] == 20.0
    table, figure = tmp_path / "pool.json", tmp_path / "pool.png"
    assert pool.main([str(a), str(b), "--json", str(table), "--figure", str(figure)]) == 0
    printed = capsys.readouterr().out
    assert "3 / 4 above 1" in printed and "best open-loop wave fitness: muscle_fish 275.00" in printed
    assert json.loads(table.read_text())["command"].startswith("python scripts/pool_claim1.py")
    assert figure.read_bytes().startswith(b"\x89PNG") and f"wrote {figure}" in printed


def test_pool_claim1_splits_each_fishs_runs_by_their_beat(tmp_path, capsys):
    a = fish_report(tmp_path / "a", "0.2.0", {"muscle_fish": {0: 30.0, 1: 20.0}, "direct_fish": {0: 10.0, 1: 30.0}})
    b = fish_report(tmp_path / "b", "0.2.1", {"muscle_fish": {0: 24.0}, "direct_fish": {0: 14.0}})
    results = json.loads((a / "results.json").read_text())
    # direct fish seed 0 of a beats at the 25-Hz limit, muscle fish seed 1 has no measured beat
    results["runs"]["direct_fish"][0]["measures"]["oscillation"]["frequency_hz"] = 25.0
    results["runs"]["muscle_fish"][1]["measures"]["oscillation"]["frequency_hz"] = None
    (a / "results.json").write_text(json.dumps(results))
    results = json.loads((b / "results.json").read_text())
    results["runs"]["direct_fish"][0]["measures"]["oscillation"]["frequency_hz"] = 20.0  # at the split: fast
    (b / "results.json").write_text(json.dumps(results))
    split = pool.pool([a, b], split_hz=20.0)["split"]
    assert split["direct_fish"]["fast"]["runs"] == {str(a): 1, str(b): 1}
    assert split["direct_fish"]["slow"]["runs"] == {str(a): 1, str(b): 0}
    assert split["direct_fish"]["fast"]["amplitudes"]["body_amplitude_deg"]["mean"] == 12.0
    assert split["direct_fish"]["slow"]["amplitudes"]["tail_amplitude_deg"]["mean"] == 30.0
    # the run without a beat is in neither group
    assert split["muscle_fish"]["slow"]["runs"] == {str(a): 1, str(b): 1}
    assert split["muscle_fish"]["fast"]["amplitudes"]["hinge_amplitude_mean_deg"]["n"] == 0
    assert "split" not in pool.pool([a, b])
    assert pool.main([str(a), str(b), "--split-frequency", "20"]) == 0
    printed = capsys.readouterr().out
    assert "at or above 20 Hz" in printed and f"direct_fish fast: {a} 1, {b} 1; body 12.0 ± 2.8" in printed
    with pytest.raises(SystemExit, match=r"--split-frequency -1\.0: give a frequency in Hz above 0"):
        pool.main([str(a), "--split-frequency", "-1"])


def test_pool_claim1_refuses_reports_it_cannot_pool_and_says_why(tmp_path):
    fish = {"muscle_fish": {0: 30.0}, "direct_fish": {0: 10.0}}
    a = fish_report(tmp_path / "a", "0.2.1", fish)
    twin = fish_report(tmp_path / "twin", "0.2.1", fish)
    longer = fish_report(tmp_path / "longer", "0.2.0", fish, generations=50)
    only_muscle = fish_report(tmp_path / "only_muscle", "0.2.0", {"muscle_fish": {0: 30.0}})
    cases = (
        ([a, twin], "muscle_fish seed 0 is also in"),
        ([a, longer], "setting budget.muscle_fish.generations = 50 differs"),
        ([a, only_muscle], "no runs of direct_fish"),
        ([a, tmp_path / "none"], "no results.json"),
        ([a, tmp_path / "a"], "given twice"),
    )
    for folders, message in cases:
        with pytest.raises(SystemExit, match=message):
            pool.main([str(f) for f in folders])
    for option in ("--json", "--figure"):
        with pytest.raises(SystemExit, match=f"{option} .*does not exist"):
            pool.main([str(a), option, str(tmp_path / "no" / "pool.out")])


DOCS = Path(__file__).resolve().parent.parent / "docs" / "experiments"


def test_one_committed_report_pooled_alone_is_its_own_claim1_table():
    # the pool recomputes scenestep20's claim-1 table (20 seeds) from the runs' measures with scipy.stats (0.2.1's
    # table, hand-counted sign and rank-sum tests, agreed too): the same verdict, ratios and p-values
    folder = DOCS / "scenestep20"
    committed = json.loads((folder / "results.json").read_text())["verdicts"]["claim1"]
    out = pool.pool([folder])
    assert out["claim1"]["verdict"] == committed["verdict"]
    for key, r in committed["ratios"].items():
        mine = out["claim1"]["ratios"][key]
        # keyed folder#seed (sorted as text) in the pool, seed in the report
        assert {k.rsplit("#", 1)[1]: v for k, v in mine["per_seed"].items()} == pytest.approx(r["per_seed"], rel=1e-12)
        for k in ("mean", "std", "geometric_mean", "sign_test_p", "rank_sum_p"):
            assert mine[k] == pytest.approx(r[k], rel=1e-12), (key, k)
        assert (mine["above_1"], mine["n"]) == (r["above_1"], r["n"])


def test_the_committed_reports_that_cannot_be_pooled_are_refused_with_the_reason():
    # (the same runs twice: test_pool_claim1_refuses_reports_it_cannot_pool_and_says_why; scenestep20's seeds 0-4 are
    # the cpu report's fish, but the scale's setting differs and is checked before the seeds)
    with pytest.raises(pool.PoolError, match="setting scene_step = False differs"):
        pool.pool([DOCS / "scenestep20", DOCS])
