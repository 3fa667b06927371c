"""``scripts/bench_rollout.py``: a bad option exits 2 naming it; a small run over two processes times interleaved
rounds and reports each side's best with every round's figure."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "bench_rollout.py"


def _bench():
    spec = importlib.util.spec_from_file_location("bench_rollout", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules["bench_rollout"] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(
    ("args", "option"),
    [(["--repeats", "0"], "--repeats"), (["--sizes", "0"], "--sizes"), (["--chunk", "-1"], "--chunk")],
)
def test_a_bad_option_exits_2_naming_it(args, option, capsys):
    with pytest.raises(SystemExit) as exc:
        _bench().main(args)
    assert exc.value.code == 2 and option in capsys.readouterr().err.strip().splitlines()[-1]


def test_a_small_split_run_reports_the_best_of_its_rounds():
    args = ["--sizes", "2", "--episode-seconds", "0.04", "--part-steps", "0", "--processes", "2", "--repeats", "2"]
    # a process of its own: the spawned workers import the script as the main module
    run = subprocess.run([sys.executable, str(SCRIPT), *args, "--no-mujoco"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    out = run.stdout
    assert "best of 2 interleaved rounds" in out and "MuJoCo comparison skipped (--no-mujoco)." in out
    rounds = [line for line in out.splitlines() if line.strip().startswith("N = 2: [")]
    figures = [float(x.replace(",", "")) for x in rounds[0].split("[")[1].rstrip("]").split(", ")]
    assert len(rounds) == 1 and len(figures) == 2  # the rounds' env-steps/s ("1,234, 1,567")
    table = next(line for line in out.splitlines() if line.split()[:3] == ["2", "2x1", "1+1"])  # a chunk each
    assert float(table.split()[6].replace(",", "")) == pytest.approx(max(figures), rel=1e-3)
