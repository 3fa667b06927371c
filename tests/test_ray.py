"""Evaluation on a Ray cluster (issue 28): the local result bit for bit, an actor killed in the middle of a generation,
a driver killed and resumed, and bad addresses refused in one line before any folder is made."""

import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from test_cli import ROOT, SCRIPT, _strip_seconds, read_log, run_script

# 4 x 2 networks, 0.3 s episodes, on the CPU device (bit for bit)
HIDE_RAY = "import sys; sys.modules['ray'] = None; from warp_animats.cli import main; sys.exit(main())"
NO_RAY = [sys.executable, "-c", HIDE_RAY]  # the command line in a process where Ray cannot be imported
SMALL = ["--subpop-size", "4", "--trials", "2", "--stagnation", "2", "--episode-seconds", "0.3", "--device", "cpu"]


@pytest.fixture(scope="module")
def cluster():
    """A local Ray of two CPUs, started by this process; yields the address of its head."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, logging_level="error")
    yield ray.get_runtime_context().gcs_address
    ray.shutdown()


def _batch(episode_seconds: float):
    """A scene and a batch of 7 random networks with start headings and per-network muscle stiffness."""
    from warp_animats.network import NetworkShape
    from warp_animats.run import scene_with_episode
    from warp_animats.scene import load_scene

    scene = scene_with_episode(load_scene("plate_fish"), episode_seconds)
    shape = NetworkShape(scene.n_inputs, 4, scene.n_outputs)
    rng = np.random.default_rng(7)
    n, muscles = 7, len(scene.muscles)
    kw = {
        "seed": 0,
        "shape": shape,
        "start_heading": rng.uniform(-0.5, 0.5, n),
        "muscle_values": {"stiffness": rng.uniform(5.0, 40.0, (n, muscles))},
    }
    return scene, rng.normal(0.0, 1.0, (n, shape.genome_size)), kw


def _reference(batch):
    from warp_animats.rollout import Evaluator

    scene, genomes, kw = batch
    return Evaluator(scene, capacity=8, device="cpu").evaluate(genomes, **kw)


@pytest.fixture(scope="module")
def batch():
    return _batch(0.5)


@pytest.fixture(scope="module")
def reference(batch):
    return _reference(batch)


@pytest.fixture(scope="module")
def long_batch():
    """The same networks over 30-s episodes: a slice of 4 takes some 0.5 s on one core (0.5-s episodes take about
    10 ms, less than Ray's round trip), so an actor killed just after the submit is always killed with its slice
    unfinished, however fast the rollouts become."""
    return _batch(30.0)


@pytest.fixture(scope="module")
def long_reference(long_batch):
    return _reference(long_batch)


def _same(a, b):
    np.testing.assert_array_equal(a.fitness, b.fitness)
    np.testing.assert_array_equal(a.failed, b.failed)
    np.testing.assert_array_equal(a.final_distance, b.final_distance)
    assert a.env_steps == b.env_steps


def test_ray_actors_give_the_local_fitness_bit_for_bit(cluster, batch, reference):
    from warp_animats.ray_eval import RayEvaluator

    scene, genomes, kw = batch
    lines = []
    with RayEvaluator(scene, capacity=8, actors=2, device="cpu", log=lines.append) as ev:
        assert ev.actor_capacity == 4
        _same(ev.evaluate(genomes, **kw), reference)
        # a smaller batch on the same actors (reused, not rebuilt): the first three networks' fitness again
        stiffness = kw["muscle_values"]["stiffness"][:3]
        few = {**kw, "start_heading": kw["start_heading"][:3], "muscle_values": {"stiffness": stiffness}}
        np.testing.assert_array_equal(ev.evaluate(genomes[:3], **few).fitness, reference.fitness[:3])
        stats = ev.stats()
        assert [s["slices"] for s in stats] == [2, 2] and all(s["env_steps_per_second"] > 0 for s in stats)
        assert all(np.isfinite(reference.fitness)) and len(set(reference.fitness)) == 7  # distinct networks
        with pytest.raises(ValueError, match="takes 1 to 8"):
            ev.evaluate(np.zeros((9, genomes.shape[1])), **kw)
    assert "2 actor(s) ready on 1 node(s)" in lines[0] and "env-steps/s per actor" in lines[-1]


def test_an_actor_killed_mid_generation_has_its_slice_run_again(cluster, long_batch, long_reference):
    import ray

    from warp_animats.ray_eval import RayEvaluator

    scene, genomes, kw = long_batch
    lines = []
    with RayEvaluator(scene, capacity=8, actors=2, device="cpu", log=lines.append) as ev:
        job = ev.submit(genomes, **kw)
        assert len(job["inflight"]) == 2 and not job["queue"]  # both slices sent out
        ray.kill(ev.slots[0].actor)  # at once: its slice (about 0.5 s) cannot have finished
        _same(ev.gather(job), long_reference)
        assert (ev.lost, ev.rerun) == (1, 1) and [s["replaced"] for s in ev.stats()] == [1, 0]
        assert any("lost an actor" in ln and "networks 0 to 3 run again" in ln for ln in lines)


@pytest.mark.slow
def test_every_busy_actor_killed_the_slices_wait_for_replacements(cluster, long_batch, long_reference):
    import ray

    from warp_animats.ray_eval import RayEvaluator

    scene, genomes, kw = long_batch
    reference = long_reference
    with RayEvaluator(scene, capacity=8, actors=2, device="cpu") as ev:
        _same(ev.gather(ev.submit(genomes, **kw)), reference)
        # the next generation: both actors killed with their slices under way; the slices wait for replacements
        job = ev.submit(genomes, **kw)
        assert len(job["inflight"]) == 2
        for s in ev.slots:
            ray.kill(s.actor)
        _same(ev.gather(job), reference)
        assert ev.lost == ev.rerun == 2 and [s["replaced"] for s in ev.stats()] == [1, 1]


@pytest.mark.slow
def test_a_ray_run_killed_and_resumed_equals_an_uninterrupted_local_run_without_ray(cluster, tmp_path):
    gens = ["--generations", "5", "--no-usd", "--heading-jitter", "20", *SMALL]
    full = tmp_path / "full"  # the local path, in a process where Ray cannot be imported
    local = subprocess.run([*NO_RAY, *gens, "--workers", "2", "--quiet", "--out", str(full)], cwd=ROOT)
    assert local.returncode == 0
    killed = tmp_path / "killed"
    proc = subprocess.Popen(
        [sys.executable, SCRIPT, *gens, "--ray", cluster, "--quiet", "--out", str(killed)],
        cwd=ROOT,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:  # the driver dies as soon as generation 2 is saved
        if (killed / "log.csv").exists() and len(read_log(killed)) >= 2:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = len(read_log(killed))
    assert 2 <= done < 5, f"killed too late ({done} generations done)"
    # an unreachable cluster on resume: refused in one line, and nothing computed is lost
    checkpoint = (killed / "checkpoint.npz").read_bytes()
    res = run_script("--resume", str(killed), "--ray", "127.0.0.1:1")
    assert res.returncode == 2 and "--ray 127.0.0.1:1: no Ray cluster answers" in res.stderr.splitlines()[-1]
    assert (killed / "checkpoint.npz").read_bytes() == checkpoint
    res = run_script("--resume", str(killed), "--ray", cluster)
    assert res.returncode == 0, res.stderr
    assert _strip_seconds(read_log(killed)) == _strip_seconds(read_log(full))
    with np.load(killed / "best.npz") as a, np.load(full / "best.npz") as b:
        np.testing.assert_array_equal(a["genome"], b["genome"])
    err = res.stderr
    assert f"ray: joined the Ray cluster at {cluster}: 1 node(s), 2 CPU(s), 0 GPU(s)" in err
    assert "ray: 2 actor(s) ready on 1 node(s)" in err and "env-steps/s per actor while evaluating" in err


def _one_error_line(res):
    lines = [ln for ln in res.stderr.splitlines() if ln.strip() and "CUDA" not in ln]
    assert res.returncode == 2 and len(lines) == 1, res.stderr
    return lines[0]


def test_bad_ray_addresses_are_refused_in_one_line_naming_the_fix(cluster):
    from warp_animats.ray_eval import connect
    from warp_animats.run import RunError

    for address, message in [
        ("127.0.0.1:1", "--ray 127.0.0.1:1: no Ray cluster answers at 127.0.0.1:1 (Connection refused)"),
        ("ray://127.0.0.1:1", "answers at 127.0.0.1:1 (Connection refused); start its head there with `ray start "
         "--head --ray-client-server-port 1`"),
        ("localhost:ray", "--ray localhost:ray: not an address; give auto"),
        ("localhost:70000", "--ray localhost:70000: not an address"),
        ("no-such-head.invalid:6379", "--ray no-such-head.invalid:6379: no Ray cluster answers"),
    ]:
        with pytest.raises(RunError) as e:
            connect(address)
        assert message in str(e.value) and "ray start --head" in str(e.value) and "\n" not in str(e.value)
    ok = connect(cluster, actors=3)
    assert (len(ok.nodes), ok.cpus, ok.gpus) == (1, 2, 0)
    with pytest.raises(RunError, match=r"--workers 3 asks for 3 actors of one CPU each, and the cluster has 2"):
        ok.actor_count("cpu")
    with pytest.raises(RunError, match="the cluster has no GPU"):
        connect(cluster).actor_count("cuda:0")
    assert connect(cluster).actor_count("cpu") == 2 and connect(cluster, actors=1).actor_count("cpu") == 1


def test_a_listener_that_is_no_ray_head_exits_2_in_one_line_before_any_folder(tmp_path):
    pytest.importorskip("ray")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        address = f"127.0.0.1:{s.getsockname()[1]}"
        env = dict(os.environ, WARP_ANIMATS_RAY_TIMEOUT="2")
        res = subprocess.run(
            [sys.executable, SCRIPT, "--ray", address, *SMALL, "--out", str(tmp_path / "x")],
            capture_output=True,
            text=True,
            timeout=120,
            env=env,
            cwd=ROOT,
        )
    assert f"--ray {address}: no Ray cluster answered there in 2 s" in _one_error_line(res)
    assert not (tmp_path / "x").exists()


def test_without_ray_installed_ray_is_refused_in_one_line(tmp_path):
    args = [*NO_RAY, *SMALL, "--ray", "--out", str(tmp_path / "x")]
    res = subprocess.run(args, capture_output=True, text=True, cwd=ROOT)
    assert "--ray needs Ray, which is not installed: pip install -e '.[ray]'" in _one_error_line(res)
    assert not (tmp_path / "x").exists()
