"""Refined impacts (``[simulation] impacts = "refined"``): a step that brings a hinge onto a hard limit, taken again in
substeps, against the plain step on a hinged pair slammed into its limit; the plain step's bits where nothing
impacts; copies independent of the batch; the recorded (replayed) step equal to the eager one; the options'
checks."""

import dataclasses

import numpy as np
import pytest

from tests.test_timestep import pose
from warp_animats import mesh, physics
from warp_animats.physics import SolverConfig
from warp_animats.water import Water
from warp_animats.world import World

PLATE = mesh.box((0.04, 0.005, 0.03), segments=1)


def slammed_pair(impacts, *, copies=1, lower=-0.15, solver="direct", drag="explicit", device="cpu"):
    """Two plates in water hinged about z with a spring toward 0 (explicit, about 16 Hz), a hard lower limit."""
    bodies = [physics.BodyDef("a", PLATE, 1000.0), physics.BodyDef("b", PLATE, 1000.0, position=(-0.04, 0.0, 0.0))]
    hinges = [
        physics.HingeDef("j", 0, 1, anchor=(-0.02, 0.0, 0.0), axis=(0.0, 0.0, 1.0), drive_ke=0.004,
                         limit_lower=lower, limit_upper=1.0)
    ]
    water = Water(drag_rule="exact", drag_integration=drag)
    return World(bodies, hinges, water=water, copies=copies, device=device, zero_order_hold=True,
                 solver=SolverConfig(solver=solver, impacts=impacts))


def swing(world, dt, theta0=0.4, seconds=0.2):
    """Released at rest bent by ``theta0``: the hinge angle and the bodies' centres every 20 ms, [samples, 1 + 6]."""
    pose(world.state, theta0)
    world.control.hold()  # at rest before: the first kick is half the spring's
    out, every = [], round(0.02 / dt)
    for n in range(round(seconds / dt)):
        world.step(dt)
        if (n + 1) % every == 0:
            out.append(np.concatenate([world.hinge_angles()[0, :1], world.com_positions()[0].ravel()]))
    return np.array(out, dtype=np.float64)


@pytest.mark.parametrize("solver, drag", [("direct", "explicit"), ("gauss_seidel", "explicit"), ("direct", "implicit")])
def test_refined_impacts_shrink_the_error_of_a_pair_slammed_into_its_limit(solver, drag):
    # released from 0.4 rad, the pair swings through 0 onto its -0.15-rad limit in its first half period (~30 ms),
    # then rings above it; the hinge angle every 20 ms against a run at 0.25 ms with the same mode
    dts = (4e-3, 2e-3)
    err = {}
    for mode in ("step", "refined"):
        ref = swing(slammed_pair(mode, solver=solver, drag=drag), 2.5e-4)
        assert np.isfinite(ref).all()
        err[mode] = [np.abs(swing(slammed_pair(mode, solver=solver, drag=drag), dt)[:, 0] - ref[:, 0]).max()
                     for dt in dts]
    # measured (8 substeps, both solvers, explicit drag): the plain step 4.8e-2 and 3.3e-2 rad (1 ms: 1.2e-2), refined
    # 6.7e-3 and 3.3e-3 (1 ms: 1.0e-3): 7x and 10x less, the error of an impact resolved at the end of a step dt / 8
    # long (still first order: 2.0x and 3.1x a halving); implicit drag 4.5e-2 and 3.2e-2 against 8.0e-3 and 2.5e-3;
    # 3 leaves room for the rest of the step's error
    for plain, refined in zip(err["step"], err["refined"]):
        assert refined < plain / 3.0, err


def test_where_nothing_impacts_refined_is_the_plain_step_bit_for_bit():
    runs = [swing(slammed_pair(mode, lower=-1.0), 2e-3) for mode in ("step", "refined")]
    np.testing.assert_array_equal(runs[0], runs[1])


def test_a_copys_result_does_not_depend_on_the_other_copies():
    # copy 0 slams into its limit, copy 1 (released from 0.1 rad) never reaches it: alone or together, the same bits
    alone = []
    for theta0 in (0.4, 0.1):
        w = slammed_pair("refined")
        pose(w.state, theta0)
        alone.append(w.state.body_q.numpy().copy())
    both = slammed_pair("refined", copies=2)
    both.state.body_q.assign(np.concatenate(alone))
    singles = []
    for q in alone:
        w = slammed_pair("refined")
        w.state.body_q.assign(q)
        singles.append(w)
    for w in (*singles, both):
        w.control.hold()
        for _ in range(60):
            w.step(2e-3)
    q = both.state.body_q.numpy()
    np.testing.assert_array_equal(q[:2], singles[0].state.body_q.numpy())
    np.testing.assert_array_equal(q[2:], singles[1].state.body_q.numpy())
    assert singles[0].hinge_angles()[0, 0] != singles[1].hinge_angles()[0, 0]


@pytest.mark.parametrize("drag", ["explicit", "implicit"])
def test_the_replayed_step_is_the_eager_one(monkeypatch, drag):
    from warp_animats import rollout
    from warp_animats.scene import load_scene

    base = load_scene("plate_fish")
    sim = dataclasses.replace(base.simulation, dt=0.0025, substeps=8, episode_seconds=0.6, impacts="refined")
    water = dataclasses.replace(base.water, drag_integration=drag)
    scene = dataclasses.replace(base, simulation=sim, water=water)
    no = scene.n_outputs

    phases = np.array([[0.0], [2.0], [4.0]])  # three copies whose impacts fall in different steps

    def wave(t):  # 12.5 Hz, a 0.5: the tail slams its limits every stroke
        return 0.5 + 0.5 * np.sin(2.0 * np.pi * 12.5 * t - np.arange(no)[None, :] + phases)

    # replayed: the substeps launched over the copies that split only; eager: over every copy, the rest returning
    replayed = rollout.Evaluator(scene, capacity=3, device="cpu").evaluate_open_loop(wave, count=3).fitness

    def eager(self):
        w = self.world
        for _ in range(self.scene.simulation.substeps):
            w.physics.step(w.state, w.next_state, w.control, self.scene.simulation.dt)
            w.state.assign(w.next_state)

    monkeypatch.setattr(rollout.Evaluator, "_physics", eager)
    ev = rollout.Evaluator(scene, capacity=3, device="cpu")
    np.testing.assert_array_equal(ev.evaluate_open_loop(wave, count=3).fitness, replayed)
    assert len(set(replayed.tolist())) == 3
    assert ev.world.physics._impacts.copy_split_before is not None


def test_the_options_are_checked_and_named():
    with pytest.raises(ValueError, match="impacts"):
        SolverConfig(impacts="exact")
    with pytest.raises(ValueError, match="impact_substeps"):
        SolverConfig(impacts="refined", impact_substeps=0)


def test_a_scene_takes_the_option_and_names_a_bad_one(tmp_path):
    from warp_animats.scene import SceneError, load_scene
    from warp_animats.scene.parse import scene_path

    # the shipped fish's own impact options taken out, then set here
    lines = scene_path("plate_fish").read_text().splitlines()
    text = "\n".join(x for x in lines if not x.startswith(("impacts =", "impact_substeps ="))) + "\n"
    text = text.replace('\ndrag_integration = "implicit"', '\ndrag_integration = "explicit"')
    good = tmp_path / "fish.toml"
    for mode, k in (("step", 8), ("refined", 4), ("refined", 3)):
        options = f'\njoint_solver = "direct"\nimpacts = "{mode}"\nimpact_substeps = {k}'
        good.write_text(text.replace('\njoint_solver = "direct"', options))
        sim = load_scene(str(good)).simulation
        assert (sim.impacts, sim.impact_substeps) == (mode, k)
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('\njoint_solver = "direct"', '\njoint_solver = "direct"\nimpacts = "located"'))
    with pytest.raises(SceneError, match="impacts"):
        load_scene(str(bad))


def test_the_step_study_takes_refined_impacts_with_either_drag(capsys):
    from warp_animats.experiments.timestep import main

    args = ["--dts", "0.005", "--seconds", "0.4", "--amplitude", "0.5", "--frequency", "12.5"]
    for drag in ("explicit", "implicit"):
        fitness = {}
        for mode in ("step", "refined"):
            assert main([*args, "--drag-integration", drag, "--impacts", mode]) == 0
            out = capsys.readouterr().out
            assert ("impacts refined" in out) == (mode == "refined")
            row = next(line for line in out.splitlines() if line.split()[:1] == ["0.005"])
            fitness[mode] = float(row.split()[2])
        assert fitness["refined"] != fitness["step"]  # the tail slams its limits within 0.4 s
    with pytest.raises(SystemExit) as err:
        main(["--dts", "0.005", "--impacts", "located"])
    assert err.value.code == 2 and "--impacts" in capsys.readouterr().err


def test_the_listed_water_and_steps_compute_only_the_listed_copies():
    import warp as wp

    from warp_animats.water import eval_water

    for solver in ("direct", "gauss_seidel"):
        w = slammed_pair("refined", copies=2, solver=solver)
        q = w.state.body_q.numpy()
        q[2:, 0] += 0.01  # copy 1 elsewhere, its hinge 1 cm apart: the projection has work in both copies
        q[3, 0] += 0.01
        w.state.body_q.assign(q)
        w.state.body_qd.assign(np.tile([[0.0, 0.0, 3.0, 0.1, 0.0, 0.0]], (4, 1)).astype(np.float32))
        # copy 1 alone, then -1: thread 0 gets copy 1, thread 1 nothing
        model, listed = w.model, wp.array([1, -1], dtype=wp.int32, device="cpu")
        full, part = w.model.state(), w.model.state()
        part.body_q.fill_(5.0)  # a sentinel the listed step must leave in copy 0
        for out, m in ((full, None), (part, listed)):
            w.state.body_f.fill_(7.0)  # a sentinel the listed water must leave
            eval_water(w.water, w.triangles, w.state.body_q, w.state.body_qd, model.body_com, w.state.body_f,
                       overwrite=True, mask=None if m is None else (m, model.bodies_per_copy))
            f = w.state.body_f.numpy().copy()
            w.physics.solver.step(w.state, out, w.control, 2e-3, mask=m)
            if m is None:
                f_full = f
            else:
                np.testing.assert_array_equal(f[2:], f_full[2:])  # the listed copy: the same bits
                assert (f[:2] == 7.0).all()  # the other: untouched
        np.testing.assert_array_equal(part.body_q.numpy()[2:], full.body_q.numpy()[2:])
        assert (part.body_q.numpy()[:2] == 5.0).all()  # copy 0: not stepped
    # the implicit drag's water writes its Jacobians for the listed copy, and nowhere else
    jac = [wp.full(4, wp.spatial_matrix(*([3.0] * 36)), dtype=wp.spatial_matrix, device="cpu") for _ in range(2)]
    for j, m in zip(jac, (None, listed)):
        eval_water(w.water, w.triangles, w.state.body_q, w.state.body_qd, model.body_com, w.state.body_f,
                   overwrite=True, drag_jac=j, mask=None if m is None else (m, model.bodies_per_copy))
    np.testing.assert_array_equal(jac[1].numpy()[2:], jac[0].numpy()[2:])
    assert (jac[1].numpy()[:2] == 3.0).all() and not (jac[0].numpy()[:2] == 3.0).all()


@pytest.mark.parametrize("drag", ["explicit", "implicit"])
def test_in_a_batch_each_copys_fitness_and_muscle_readings_are_its_own(drag):
    from warp_animats import rollout
    from warp_animats.scene import load_scene

    base = load_scene("plate_fish")
    sim = dataclasses.replace(base.simulation, dt=0.0025, substeps=8, episode_seconds=0.4, impacts="refined")
    water = dataclasses.replace(base.water, drag_integration=drag)
    scene = dataclasses.replace(base, simulation=sim, water=water)
    lags = np.arange(scene.n_outputs)[None, :]
    phases = np.array([[0.0], [2.0]])  # two strokes whose impacts fall in different steps

    def waves(rows):
        return lambda t: 0.5 + 0.5 * np.sin(2.0 * np.pi * 12.5 * t - lags + phases[rows])

    batch = rollout.Evaluator(scene, capacity=2, device="cpu").evaluate_open_loop(waves([0, 1]), count=2, record=[0, 1])
    for c in range(2):
        alone = rollout.Evaluator(scene, capacity=1, device="cpu").evaluate_open_loop(waves([c]), count=1, record=[0])
        assert batch.fitness[c] == alone.fitness[0]
        np.testing.assert_array_equal(batch.recording.muscle_force[:, c], alone.recording.muscle_force[:, 0])
