"""Muscle parameters evolved with the network (paper section 6.4): gene decoding, per-copy muscles in a batch, the
best animat's muscles written into its scene, and bad ranges named (issue: reproduce the paper)."""

import dataclasses

import numpy as np
import pytest

from warp_animats.muscle_genes import MuscleGenes
from warp_animats.network import NetworkShape
from warp_animats.rollout import Evaluator
from warp_animats.run import scene_with_episode
from warp_animats.scene import load_scene

RANGES = (("stiffness", 0.0, 100.0), ("damping", 0.0, 2.0), ("rest_length_scale", 0.8, 1.2))


@pytest.fixture(scope="module")
def frog():
    return load_scene("frog")


def test_genes_decode_into_their_ranges_per_command_shared_by_both_legs(frog):
    genes = MuscleGenes(RANGES)
    commands = MuscleGenes.commands(frog)
    assert commands == list(range(9)) and genes.gene_count(frog) == 27
    g = np.zeros((3, 27))
    g[1] = 40.0  # the sigmoid saturates: the top of every range
    g[2] = -40.0
    g[0, 0 * 9 + 4] = 2.0  # stiffness of command 4 only (parameter-major layout)
    values = genes.decode(frog, g)
    assert set(values) == {"stiffness", "damping", "rest_length_scale"}
    for name, low, high in RANGES:
        v = values[name]
        assert v.shape == (3, len(frog.muscles))
        np.testing.assert_allclose(v[1], high)
        np.testing.assert_allclose(v[2], low, atol=1e-12)
    sig = 1.0 / (1.0 + np.exp(-2.0))
    for i, m in enumerate(frog.muscles):  # the left and right copy of a muscle share one output, so one value
        expected = 100.0 * sig if m.command == 4 else 50.0
        assert values["stiffness"][0, i] == pytest.approx(expected), m.name
        assert values["damping"][0, i] == pytest.approx(1.0)
    one = genes.decode(frog, g[0])
    np.testing.assert_array_equal(one["stiffness"], values["stiffness"][0])


@pytest.mark.parametrize(
    "ranges, message",
    [
        ((("hardness", 0.0, 1.0),), "parameter must be one of"),
        ((("damping", 0.0, 1.0), ("damping", 0.0, 2.0)), "'damping' is given twice"),
        ((("stiffness", 5.0, 1.0),), "needs 0 <= low <= high"),
        ((("stiffness", -1.0, 1.0),), "needs 0 <= low <= high"),
        ((("rest_length_scale", 0.0, 1.0),), "needs 0 < low <= high"),
        ((("damping", 0.0, float("nan")),), "high must be a finite number"),
        ((), "at least one"),
    ],
)
def test_bad_ranges_are_named(ranges, message):
    with pytest.raises(ValueError, match=message):
        MuscleGenes(ranges)


def test_a_scene_without_muscles_has_no_muscle_genes():
    with pytest.raises(ValueError, match="scene 'plate_fish_direct' has no muscles"):
        MuscleGenes(RANGES).gene_count(load_scene("plate_fish_direct"))


def test_wrong_gene_count_is_named(frog):
    with pytest.raises(ValueError, match=r"27 values per animat \(3 parameters x 9 muscle commands"):
        MuscleGenes(RANGES).decode(frog, np.zeros((2, 26)))


def test_per_copy_muscles_swim_as_the_scene_with_those_muscles(frog, device):
    # A batch whose copies carry their own muscle parameters must give each copy the fitness of a one-copy model
    # built from a scene file with those parameters (what best.npz's reader rebuilds): bit for bit, since the same
    # float32 values reach the same kernel. Then a batch without values is the scene's again.
    scene = scene_with_episode(frog, 0.4)
    genes = MuscleGenes(RANGES)
    rng = np.random.default_rng(3)
    shape = NetworkShape(scene.n_inputs, scene.controller.hidden, scene.n_outputs)
    networks = rng.uniform(-3.0, 3.0, (3, shape.genome_size))
    muscle_genes = rng.uniform(-4.0, 4.0, (3, genes.gene_count(scene)))
    batch = Evaluator(scene, capacity=4, device=device)
    plain = batch.evaluate(networks)
    evolved = batch.evaluate(networks, muscle_values=genes.decode(scene, muscle_genes))
    again = batch.evaluate(networks)
    np.testing.assert_array_equal(again.fitness, plain.fitness)
    batch.evaluate(networks, muscle_values=genes.decode(scene, muscle_genes))
    hold = np.full((3, scene.n_outputs), 0.5)
    open_loop = batch.evaluate_open_loop(lambda t: hold, count=3)  # an open-loop batch swims the scene's muscles
    assert (
        open_loop.fitness[0]
        == Evaluator(scene, capacity=1, device=device).evaluate_open_loop(lambda t: hold[:1]).fitness[0]
    )
    assert np.all(np.abs(evolved.fitness - plain.fitness) > 1e-4)  # the muscles matter
    for i in range(3):
        own = genes.apply(scene, muscle_genes[i])
        alone = Evaluator(own, capacity=1, device=device).evaluate(networks[i : i + 1])
        assert alone.fitness[0] == evolved.fitness[i], i
    with pytest.raises(ValueError, match=r"muscle_values\['damping'\] must have shape \(3, 18\)"):
        batch.evaluate(networks, muscle_values={"damping": np.zeros((3, 17))})
    with pytest.raises(ValueError, match="unknown parameter 'sigma'"):
        batch.evaluate(networks, muscle_values={"sigma": np.zeros((3, 18))})


def test_rest_length_scale_scales_the_natural_length(frog, device):
    from warp_animats.animat import Animat

    plain = Animat(frog, copies=1, device=device).world.muscles
    scaled_scene = dataclasses.replace(
        frog, muscles=tuple(dataclasses.replace(m, rest_length_scale=1.25) for m in frog.muscles)
    )
    scaled = Animat(scaled_scene, copies=1, device=device).world.muscles
    np.testing.assert_allclose(scaled.rest_length_host, 1.25 * plain.rest_length_host, rtol=1e-12)
    np.testing.assert_allclose(scaled.muscle_rest_length.numpy(), 1.25 * plain.muscle_rest_length.numpy(), rtol=1e-6)


def test_rest_length_scale_in_a_scene_file_is_checked(tmp_path):
    from warp_animats.scene import SceneError, scene_path

    text = scene_path("frog").read_text()
    bad = text.replace('kind = "viscoelastic"', 'kind = "viscoelastic"\nrest_length_scale = 0.0', 1)
    assert bad != text
    path = tmp_path / "frog.toml"
    path.write_text(bad)
    with pytest.raises(SceneError, match="rest_length_scale"):
        load_scene(path)
