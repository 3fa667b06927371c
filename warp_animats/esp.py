"""Enforced Sub-Populations (ESP) with delta coding, an ask/tell neuro-evolution optimizer.

ESP (Gomez & Miikkulainen 1997, 1998, 1999) evolves *neurons* rather than networks: every hidden unit of the
three-layer recurrent network of :mod:`warp_animats.network` has its own subpopulation of chromosomes, and a network
is formed by taking one chromosome from every subpopulation. This module follows the published ESP 3.0 algorithm:

* **Chromosomes.** Hidden neuron ``j``'s chromosome is its input weights, recurrent weights, output weights and
  threshold, in exactly the layout of :mod:`warp_animats.network` (length ``C = I + H + O + 1``). The genome ends
  with the ``O`` output thresholds ``phi``; with ``evolve_output_bias=True`` (default) they are evolved as one extra
  subpopulation of chromosomes of length ``O`` that takes part in every network like a hidden unit does (selection,
  credit, recombination, mutation, delta coding). With ``evolve_output_bias=False`` ``phi`` stays 0.
* **Extra genes** (``extra_genes=E > 0``): genes that are not part of the network (e.g. evolved muscle parameters)
  are appended to every genome after the network's ``G`` weights and evolved as one more subpopulation of
  chromosomes of length ``E``, exactly like ``phi``; :meth:`ESP.split` separates the two parts. Size adaptation
  and lesion rounds act on the network part only and keep the extra genes.
* **Evaluation.** Each generation forms ``subpop_size * trials`` networks. For every subpopulation the network
  slots are filled by ``trials`` independent random permutations of its neurons laid end to end, so every neuron
  takes part in exactly ``trials`` networks (the reference code picks uniformly at random, which gives ``trials``
  per neuron only on average and may leave a neuron unevaluated). A neuron's fitness is the mean fitness of the
  networks it was in.
* **Recombination**, inside each subpopulation: sort by fitness; the top quarter breeds; neuron ``j`` mates with a
  random better-ranked neuron (the best one with a random neuron of the top quarter); one-point crossover gives two
  children per mating, which replace the bottom half (the cut point is uniform in ``1 .. L-1``, so each child has
  genes of both parents; a chromosome of length 1, e.g. ``phi`` of a one-output network, is copied and changes only
  by mutation). Each neuron of the bottom half then has one randomly chosen weight perturbed, with probability
  ``mutation_rate``, by Cauchy noise ``mutation_scale * tan(pi * u)`` redrawn while its magnitude exceeds
  ``cauchy_cut``. Ties in fitness keep their index order (stable sort), so runs are deterministic.
* **Delta coding.** When the best fitness has not improved (strictly) for ``stagnation`` generations, every
  subpopulation ``i`` is refilled with neuron ``i`` of the best network plus Cauchy noise of scale ``burst_scale``
  on every weight (burst mutation), and the count of stagnant generations restarts. The burst takes the place of
  that generation's recombination: the fitness values of the replaced neurons are stale, so the burst population is
  first evaluated, untouched, in the next generation. Before any finite fitness there is no network to centre on
  and no burst.
* **Network size** (``adapt_size=True``): at the second stagnation in a row without improvement (that is, a burst
  did not help), a *lesion round* evaluates the best network with each hidden unit in turn silenced; the count then
  restarts, so sizes are adapted at every second stagnation. The lesion round is an extra ask/tell round, so a
  batched evaluator needs no callback: after the :meth:`ESP.tell` that reports ``lesion_pending``, :meth:`ESP.ask`
  returns the ``H`` lesioned genomes (same layout, see :func:`lesion_genome`) instead of a generation, and the next
  :meth:`ESP.tell` takes their ``H`` fitness values (they count as evaluations and may become the best network).
  If some lesioned network still *keeps* ``lesion_threshold`` (0.8) of the best fitness (see
  :func:`keeps_fitness`), the unit whose lesioned network scored best (ties: the lowest index) is removed, with its
  subpopulation; otherwise a subpopulation of random neurons is added. When ``H`` changes, every chromosome's
  recurrent block loses or gains the corresponding weight (see :func:`remove_hidden_unit`,
  :func:`add_hidden_unit`). A burst follows either way (a just-added subpopulation stays random). With one hidden
  unit nothing can be removed, so a unit is added without a lesion round.
* **Termination.** :meth:`ESP.should_stop` is true after ``max_generations`` generations or once a network has
  reached ``target_fitness``. The reference code ends a generation as soon as a network reaches the target; a
  batched evaluator evaluates whole generations, so the state records ``evaluations_to_target``, the evaluation
  count up to and including the first network that reached it, which is what the reference code would report.

Fitness is minimized or maximized (``minimize``, default ``False`` like the reference code, whose pole-balancing
fitness is a step count; the swimming-animat presets minimize the summed distance to the light). NaN and infinite
fitness values count as the worst: such a network can never become the best network, and for neuron credit its
fitness is replaced by the worst finite fitness of the same ask/tell round.

Typical use::

    esp = ESP(ESPConfig.preset("plate_fish"))
    state = esp.init(0)
    while not esp.should_stop(state):
        genomes, state = esp.ask(state)  # float64 [n_networks, G + E]: state.shape's genome + extra genes
        state, info = esp.tell(state, evaluate(genomes))  # fitness [n_networks]
    genome, fitness = esp.best(state)

The state is an explicit :class:`ESPState`; :meth:`ask` and :meth:`tell` return new states and never modify the
one they are given. :meth:`ESPState.save` / :meth:`ESPState.load` write and read it as one ``.npz`` file (arrays plus
a JSON string for the scalars and the RNG state, no pickle) so that a resumed run is bit-identical to an
uninterrupted one.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from warp_animats.network import NetworkShape

__all__ = [
    "ESP",
    "ESPConfig",
    "ESPInfo",
    "ESPState",
    "add_hidden_unit",
    "keeps_fitness",
    "lesion_genome",
    "remove_hidden_unit",
    "truncated_cauchy",
]

_STATE_FORMAT = "warp_animats.esp/1"
# States with extra genes get a new format name, so that code predating them refuses them instead of silently
# dropping the extra subpopulation; states without extra genes keep the old name and stay readable by it.
_STATE_FORMAT_EXTRA = "warp_animats.esp/2"
_META_KEY = "__esp_meta__"


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _is_real(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


@dataclass(frozen=True, kw_only=True)
class ESPConfig:
    """All ESP parameters. Defaults are those of the ESP 3.0 reference code unless noted.

    Attributes:
        n_inputs: Network inputs ``I`` (>= 1).
        n_hidden: Hidden units ``H`` = number of neuron subpopulations (>= 1); the initial size when
            ``adapt_size`` is on.
        n_outputs: Network outputs ``O`` (>= 1).
        subpop_size: Neurons per subpopulation (>= 4, so that the breeding top quarter is not empty). Default 40.
        trials: Networks each neuron takes part in per generation (>= 1); a generation evaluates
            ``subpop_size * trials`` networks. Default 10.
        mutation_rate: Probability that a bottom-half neuron gets one weight mutated, in [0, 1]. Default 0.4.
        mutation_scale: Scale of the Cauchy mutation noise (> 0). Default 0.3.
        stagnation: Generations without improvement of the best fitness that trigger delta coding (>= 1). Default
            20 (reference code); the swimming-animat paper uses 10.
        burst_scale: Scale of the Cauchy noise of a burst (> 0). Default 0.3.
        cauchy_cut: Cauchy samples with magnitude above this are redrawn (> 0). Default 10.
        init_range: Initial weights are uniform in ``[-init_range, init_range]`` (> 0). Default 6.
        minimize: Whether lower fitness is better. Default ``False`` (maximize, as the reference code); the paper
            presets minimize.
        target_fitness: Stop once a network reaches this fitness (``<=`` when minimizing, ``>=`` otherwise); ``None``
            (default) for no target.
        max_generations: Stop after this many generations; ``None`` (default) for no limit.
        adapt_size: Whether to add/remove hidden units after repeated stagnation. Default ``False``.
        lesion_threshold: Fraction of the best fitness a lesioned network must keep for its unit to be removed, in
            (0, 1]. Default 0.8.
        evolve_output_bias: Whether the output thresholds ``phi`` are evolved (as one extra subpopulation of
            chromosomes of length ``O``); if ``False`` they stay 0. Default ``True``.
        extra_genes: Genes appended to every genome after the network's ``G`` weights (e.g. evolved muscle
            parameters, see :mod:`warp_animats.muscle_genes`), evolved as one more subpopulation of chromosomes of
            length ``E`` that takes part in every network like a hidden unit does (selection, credit,
            recombination, mutation, delta coding); initialised like the weights. 0 (default): none.
    """

    n_inputs: int
    n_hidden: int
    n_outputs: int
    subpop_size: int = 40
    trials: int = 10
    mutation_rate: float = 0.4
    mutation_scale: float = 0.3
    stagnation: int = 20
    burst_scale: float = 0.3
    cauchy_cut: float = 10.0
    init_range: float = 6.0
    minimize: bool = False
    target_fitness: float | None = None
    max_generations: int | None = None
    adapt_size: bool = False
    lesion_threshold: float = 0.8
    evolve_output_bias: bool = True
    extra_genes: int = 0

    def __post_init__(self):
        for name in ("n_inputs", "n_hidden", "n_outputs", "trials", "stagnation"):
            value = getattr(self, name)
            if not _is_int(value) or value < 1:
                raise ValueError(f"ESPConfig.{name} must be a positive integer, got {value!r}")
        if not _is_int(self.extra_genes) or self.extra_genes < 0:
            raise ValueError(f"ESPConfig.extra_genes must be a non-negative integer, got {self.extra_genes!r}")
        if not _is_int(self.subpop_size) or self.subpop_size < 4:
            raise ValueError(
                f"ESPConfig.subpop_size must be an integer >= 4 (its top quarter breeds), got {self.subpop_size!r}"
            )
        if self.max_generations is not None and (not _is_int(self.max_generations) or self.max_generations < 1):
            raise ValueError(
                f"ESPConfig.max_generations must be None or a positive integer, got {self.max_generations!r}"
            )
        if not _is_real(self.mutation_rate) or not 0.0 <= self.mutation_rate <= 1.0:  # NaN fails the test too
            raise ValueError(f"ESPConfig.mutation_rate must be a number in [0, 1], got {self.mutation_rate!r}")
        if not _is_real(self.lesion_threshold) or not 0.0 < self.lesion_threshold <= 1.0:
            raise ValueError(f"ESPConfig.lesion_threshold must be a number in (0, 1], got {self.lesion_threshold!r}")
        for name in ("mutation_scale", "burst_scale", "cauchy_cut", "init_range"):
            value = getattr(self, name)
            if not _is_real(value) or not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"ESPConfig.{name} must be a finite positive number, got {value!r}")
        if self.target_fitness is not None and (
            not _is_real(self.target_fitness) or not math.isfinite(self.target_fitness)
        ):
            raise ValueError(f"ESPConfig.target_fitness must be None or a finite number, got {self.target_fitness!r}")
        for name in ("minimize", "adapt_size", "evolve_output_bias"):
            value = getattr(self, name)
            if not isinstance(value, (bool, np.bool_)):
                raise ValueError(f"ESPConfig.{name} must be a bool, got {value!r}")

    @property
    def shape(self) -> NetworkShape:
        """The initial network shape ``n_inputs``-``n_hidden``-``n_outputs``."""
        return NetworkShape(self.n_inputs, self.n_hidden, self.n_outputs)

    @property
    def networks_per_generation(self) -> int:
        """``subpop_size * trials``."""
        return self.subpop_size * self.trials

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-serialisable dict."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ESPConfig:
        """Inverse of :meth:`to_dict`."""
        return cls(**data)

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> ESPConfig:
        """A named configuration, with any field overridden by keyword.

        Presets:
            ``"plate_fish"``: the paper's plate fish, 9-9-3 network, subpopulations of 10, 10 trials, delta coding
            after 10 stagnant generations, 50 generations, minimizing the summed distance to the light.
            ``"plate_fish_direct"``: the same with 5 outputs (9-9-5).
            ``"frog"``: the paper's frog, 6-14-9, subpopulations of 500, 10 trials, stagnation 10, 500 generations,
            minimizing.
            ``"reference"``: the ESP 3.0 reference defaults (5 hidden units, 40 neurons per subpopulation, 10
            trials, stagnation 20, maximizing); ``n_inputs`` and ``n_outputs`` must be given as overrides.

        Args:
            name: One of the names above.
            **overrides: Fields to replace.

        Returns:
            The validated configuration.
        """
        paper = {"subpop_size": 10, "trials": 10, "stagnation": 10, "max_generations": 50, "minimize": True}
        presets: dict[str, dict[str, Any]] = {
            "plate_fish": {"n_inputs": 9, "n_hidden": 9, "n_outputs": 3, **paper},
            "plate_fish_direct": {"n_inputs": 9, "n_hidden": 9, "n_outputs": 5, **paper},
            "frog": {
                **paper,
                "n_inputs": 6,
                "n_hidden": 14,
                "n_outputs": 9,
                "subpop_size": 500,
                "max_generations": 500,
            },
            "reference": {"n_hidden": 5, "subpop_size": 40, "trials": 10, "stagnation": 20, "minimize": False},
        }
        if name not in presets:
            raise ValueError(f"unknown ESPConfig preset {name!r}; known: {sorted(presets)}")
        params = {**presets[name], **overrides}
        for required in ("n_inputs", "n_outputs"):
            if required not in params:
                raise ValueError(f"ESPConfig.preset({name!r}) needs {required}=... as an override")
        unknown = set(params) - {f.name for f in dataclasses.fields(cls)}
        if unknown:
            raise ValueError(f"unknown ESPConfig field(s) {sorted(unknown)}")
        return cls(**params)


@dataclass(eq=False)
class ESPState:
    """Everything an ESP run needs to continue; returned by :meth:`ESP.init`, :meth:`ESP.ask` and :meth:`ESP.tell`.

    Attributes:
        n_inputs: Network inputs ``I``.
        n_hidden: Current number of hidden units ``H`` (changes only with ``adapt_size``).
        n_outputs: Network outputs ``O``.
        subpops: Hidden-neuron subpopulations, float64 [H, P, C] with ``C = I + H + O + 1``.
        phi_subpop: The output-threshold subpopulation, float64 [P, O], or ``None`` when ``phi`` is not evolved.
        fitness_sum: Per-neuron sum of the (sanitised, maximisation-oriented) fitness of the networks it was in
            during the last told generation, float64 [S, P] with ``S = H (+1 for phi) (+1 for extra genes)``; the
            rows are the hidden subpopulations, then phi's, then the extra genes' (the last row). Indexed as the
            subpopulations were *before* that generation's recombination or burst.
        fitness_count: Matching number of networks per neuron, int64 [S, P].
        best_genome: The best network ever found (its layout has ``best_n_hidden`` hidden units, followed by the
            ``E`` extra genes), or ``None``.
        best_fitness: Its fitness (as told), NaN before any finite fitness.
        best_n_hidden: Hidden units of ``best_genome`` (0 before any).
        centre_genome: The best network in the current layout, around which bursts are centred, or ``None``; it
            equals ``best_genome`` unless ``H`` changed since (then it is that network with the unit removed, or
            with an inert unit added; its extra genes are those of ``best_genome``).
        generation: Completed generations (lesion rounds are not generations).
        evaluations: Fitness values told so far.
        stagnant_generations: Generations since the best fitness last improved, reset by each burst.
        stagnations_without_improvement: Stagnation events since the best fitness last improved (size adaptation
            happens at the second).
        bursts: Delta-coding bursts so far.
        evaluations_to_target: Evaluations up to and including the first network that reached ``target_fitness``,
            or ``None``.
        rng_state: ``bit_generator.state`` of the run's PCG64 generator (JSON-serialisable).
        pending_kind: ``"generation"`` or ``"lesion"`` when genomes were asked and not yet told, else ``None``.
        pending_composition: For a pending generation, the neuron index taken from each subpopulation by each
            network, int64 [N, S]; else ``None``.
        extra_subpop: The extra-gene subpopulation, float64 [P, E], or ``None`` when ``E == 0``
            (``ESPConfig.extra_genes``).
    """

    n_inputs: int
    n_hidden: int
    n_outputs: int
    subpops: np.ndarray
    phi_subpop: np.ndarray | None
    fitness_sum: np.ndarray
    fitness_count: np.ndarray
    best_genome: np.ndarray | None
    best_fitness: float
    best_n_hidden: int
    centre_genome: np.ndarray | None
    generation: int
    evaluations: int
    stagnant_generations: int
    stagnations_without_improvement: int
    bursts: int
    evaluations_to_target: int | None
    rng_state: dict[str, Any]
    pending_kind: str | None = None
    pending_composition: np.ndarray | None = None
    extra_subpop: np.ndarray | None = None

    @property
    def shape(self) -> NetworkShape:
        """The current network shape."""
        return NetworkShape(self.n_inputs, self.n_hidden, self.n_outputs)

    @property
    def best_shape(self) -> NetworkShape | None:
        """The shape of ``best_genome`` (``None`` before any)."""
        return None if self.best_genome is None else NetworkShape(self.n_inputs, self.best_n_hidden, self.n_outputs)

    @property
    def extra_genes(self) -> int:
        """Extra genes ``E`` after the network part of every genome (0 without an extra subpopulation)."""
        return 0 if self.extra_subpop is None else self.extra_subpop.shape[1]

    @property
    def subpop_size(self) -> int:
        """Neurons per subpopulation ``P``."""
        return self.subpops.shape[1]

    @property
    def solved(self) -> bool:
        """Whether a network has reached the target fitness."""
        return self.evaluations_to_target is not None

    def copy(self) -> ESPState:
        """A deep copy."""
        values = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            values[f.name] = value.copy() if isinstance(value, np.ndarray) else copy.deepcopy(value)
        return ESPState(**values)

    _ARRAYS = (
        "subpops",
        "phi_subpop",
        "extra_subpop",
        "fitness_sum",
        "fitness_count",
        "best_genome",
        "centre_genome",
        "pending_composition",
    )

    def to_arrays(self) -> tuple[dict[str, np.ndarray], str]:
        """Splits the state into numeric arrays and a JSON string, e.g. to embed it in a larger checkpoint.

        Returns:
            ``(arrays, meta)``: arrays keyed by field name (``None`` fields left out, ``best_fitness`` as a 0-d
            array so that NaN needs no JSON extension) and the JSON text of the remaining fields. A state without
            extra genes gives exactly the keys and text of the format before extra genes existed.
        """
        arrays = {name: getattr(self, name).copy() for name in self._ARRAYS if getattr(self, name) is not None}
        arrays["best_fitness"] = np.array(self.best_fitness, dtype=np.float64)
        meta = {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if f.name not in self._ARRAYS and f.name != "best_fitness"
        }
        meta["format"] = _STATE_FORMAT if self.extra_subpop is None else _STATE_FORMAT_EXTRA
        return arrays, json.dumps(meta, allow_nan=False, sort_keys=True)

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], meta: str) -> ESPState:
        """Inverse of :meth:`to_arrays`; also reads states written before extra genes existed (``extra_subpop``
        ``None``).

        Args:
            arrays: Arrays keyed by field name (other keys are ignored).
            meta: The JSON string.

        Returns:
            The state.
        """
        data = json.loads(meta)
        if data.pop("format", None) not in (_STATE_FORMAT, _STATE_FORMAT_EXTRA):
            raise ValueError(f"meta is not an ESP state of format {_STATE_FORMAT!r} or {_STATE_FORMAT_EXTRA!r}")
        for name in cls._ARRAYS:
            dtype = np.int64 if name in ("fitness_count", "pending_composition") else np.float64
            data[name] = np.array(arrays[name], dtype=dtype) if name in arrays else None
        data["best_fitness"] = float(arrays["best_fitness"])
        return cls(**data)

    def save(self, path: str | os.PathLike) -> None:
        """Writes the state to one ``.npz`` file at exactly ``path`` (arrays plus the JSON string; no pickle)."""
        arrays, meta = self.to_arrays()
        with open(path, "wb") as f:
            np.savez(f, **arrays, **{_META_KEY: np.array(meta)})

    @classmethod
    def load(cls, path: str | os.PathLike) -> ESPState:
        """Reads a state written by :meth:`save` (with ``allow_pickle=False``)."""
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files if key != _META_KEY}
            meta = str(data[_META_KEY])
        return cls.from_arrays(arrays, meta)


@dataclass(frozen=True)
class ESPInfo:
    """What one :meth:`ESP.tell` did.

    Attributes:
        kind: ``"generation"`` or ``"lesion"`` (a lesion round of the size adaptation).
        generation: Completed generations after this tell.
        evaluations: Cumulative fitness values told.
        evaluations_this_step: Fitness values in this tell.
        best: Best finite fitness of this tell (NaN if none was finite).
        mean: Mean of the finite fitness values of this tell (NaN if none).
        worst: Worst finite fitness of this tell (NaN if none).
        n_nonfinite: NaN/inf fitness values in this tell.
        best_so_far: Best fitness ever (NaN if none finite yet).
        improved: Whether this tell improved the best fitness.
        delta_coding: Whether a burst (delta coding) was made at the end of this tell.
        lesion_pending: Whether the next ask is a lesion round.
        size_change: ``None``, ``"removed j"`` (hidden unit ``j`` removed) or ``"added"``.
        n_hidden: Hidden units after this tell.
        solved: Whether a network has reached the target fitness.
    """

    kind: str
    generation: int
    evaluations: int
    evaluations_this_step: int
    best: float
    mean: float
    worst: float
    n_nonfinite: int
    best_so_far: float
    improved: bool
    delta_coding: bool
    lesion_pending: bool
    size_change: str | None
    n_hidden: int
    solved: bool

    def to_dict(self) -> dict[str, Any]:
        """The fields as a dict."""
        return dataclasses.asdict(self)


def truncated_cauchy(rng: np.random.Generator, scale: float, size: Any, *, cut: float = 10.0) -> np.ndarray:
    """Cauchy samples ``scale * tan(pi * u)``, each redrawn while its magnitude exceeds ``cut`` (as ESP 3.0).

    Args:
        rng: Random generator.
        scale: Cauchy scale.
        size: Output shape.
        cut: Largest magnitude kept.

    Returns:
        float64 samples of shape ``size``.
    """
    out = scale * np.tan(np.pi * rng.random(size))
    bad = ~(np.abs(out) <= cut)
    while bad.any():
        out[bad] = scale * np.tan(np.pi * rng.random(int(bad.sum())))
        bad = ~(np.abs(out) <= cut)
    return out


def keeps_fitness(lesioned: float, best: float, *, fraction: float, minimize: bool) -> bool:
    """Whether a lesioned network "keeps" ``fraction`` of the best fitness.

    The ratio is taken on the quality scale, so that it means the same for both signs and both directions:
    maximizing, ``lesioned >= fraction * best`` if ``best >= 0`` else ``lesioned >= best / fraction``; minimizing,
    ``lesioned <= best / fraction`` if ``best >= 0`` else ``lesioned <= fraction * best``. For example, with
    ``fraction=0.8`` a minimized best of 10 is kept by any lesioned fitness up to 12.5. Non-finite ``lesioned``
    never keeps.

    Args:
        lesioned: Fitness of the lesioned network.
        best: Fitness of the intact best network.
        fraction: Fraction to keep, in (0, 1].
        minimize: Whether lower fitness is better.

    Returns:
        The verdict.
    """
    if not math.isfinite(lesioned):
        return False
    s_les, s_best = (-lesioned, -best) if minimize else (lesioned, best)
    threshold = fraction * s_best if s_best >= 0 else s_best / fraction
    return s_les >= threshold


def _chromosomes(genome: np.ndarray, shape: NetworkShape) -> tuple[np.ndarray, np.ndarray]:
    genome = np.asarray(genome, dtype=np.float64)
    if genome.shape != (shape.genome_size,):
        raise ValueError(f"genome must have shape [{shape.genome_size}] for {shape}, got {genome.shape}")
    h_c = shape.n_hidden * shape.chromosome_size
    return genome[:h_c].reshape(shape.n_hidden, shape.chromosome_size).copy(), genome[h_c:].copy()


def lesion_genome(genome: np.ndarray, shape: NetworkShape, unit: int) -> np.ndarray:
    """The genome with hidden unit ``unit`` silenced, in the same layout.

    Zeroing the unit's output weights and its recurrent weights into the *other* units makes the network compute
    exactly what it computes with the unit removed (:func:`remove_hidden_unit`), while a batched evaluator keeps one
    genome size.

    Args:
        genome: One flat genome [G].
        shape: Its network shape.
        unit: Hidden unit to silence.

    Returns:
        The lesioned genome [G].
    """
    chrom, phi = _chromosomes(genome, shape)
    i_n, h_n = shape.n_inputs, shape.n_hidden
    others = np.arange(h_n) != unit
    chrom[others, i_n + unit] = 0.0
    chrom[unit, i_n + h_n : i_n + h_n + shape.n_outputs] = 0.0
    return np.concatenate([chrom.ravel(), phi])


def remove_hidden_unit(genome: np.ndarray, shape: NetworkShape, unit: int) -> np.ndarray:
    """The genome of the network without hidden unit ``unit`` (layout of ``shape.with_hidden(H - 1)``).

    Args:
        genome: One flat genome [G].
        shape: Its network shape (``n_hidden >= 2``).
        unit: Hidden unit to remove.

    Returns:
        The smaller genome.
    """
    if shape.n_hidden < 2:
        raise ValueError("remove_hidden_unit needs a network with at least 2 hidden units")
    chrom, phi = _chromosomes(genome, shape)
    chrom = np.delete(np.delete(chrom, unit, axis=0), shape.n_inputs + unit, axis=1)
    return np.concatenate([chrom.ravel(), phi])


def add_hidden_unit(genome: np.ndarray, shape: NetworkShape, chromosome: np.ndarray | None = None) -> np.ndarray:
    """The genome with one more hidden unit appended (layout of ``shape.with_hidden(H + 1)``).

    The existing units get a recurrent weight 0 from the new unit, so with the default all-zero chromosome (no
    output weights) the new unit is inert and the network computes what it computed before.

    Args:
        genome: One flat genome [G].
        shape: Its network shape.
        chromosome: The new unit's chromosome (length of the new ``C``), zeros by default.

    Returns:
        The larger genome.
    """
    chrom, phi = _chromosomes(genome, shape)
    new = shape.with_hidden(shape.n_hidden + 1)
    chrom = np.insert(chrom, shape.n_inputs + shape.n_hidden, 0.0, axis=1)
    extra = np.zeros(new.chromosome_size) if chromosome is None else np.asarray(chromosome, dtype=np.float64)
    if extra.shape != (new.chromosome_size,):
        raise ValueError(f"chromosome must have shape [{new.chromosome_size}], got {extra.shape}")
    return np.concatenate([chrom.ravel(), extra, phi])


def _recombine(pops: np.ndarray, fitness: np.ndarray, rng: np.random.Generator, config: ESPConfig) -> np.ndarray:
    """ESP 3.0 recombination and mutation of ``K`` subpopulations ``pops`` [K, P, L] with neuron fitness [K, P]."""
    k_n, p_n, l_n = pops.shape
    # Stable sort on the negated score: best first, ties keep their index order (deterministic).
    order = np.argsort(-fitness, axis=1, kind="stable")
    pops = np.take_along_axis(pops, order[:, :, None], axis=1)
    n_breed = p_n // 4
    ranks = np.arange(n_breed)
    # Neuron j mates with a random better neuron (rand % j); the best with one of the top quarter (rand % n_breed).
    mate = rng.integers(0, np.broadcast_to(np.where(ranks == 0, n_breed, ranks), (k_n, n_breed)))
    parent1 = pops[:, :n_breed]
    parent2 = np.take_along_axis(pops, mate[:, :, None], axis=1)
    if l_n > 1:
        cross = rng.integers(1, l_n, size=(k_n, n_breed))  # a real cut: each child gets genes of both parents
        first = np.arange(l_n)[None, None, :] < cross[:, :, None]
    else:
        first = np.ones((k_n, n_breed, 1), dtype=bool)
    child1 = np.where(first, parent1, parent2)
    child2 = np.where(first, parent2, parent1)
    pops[:, p_n - 1 - 2 * ranks] = child1
    pops[:, p_n - 2 - 2 * ranks] = child2
    # Mutation: each bottom-half neuron, with probability mutation_rate, gets one random weight perturbed.
    bottom = np.arange(p_n // 2, p_n)
    hit = rng.random((k_n, bottom.size)) < config.mutation_rate
    kk, bb = np.nonzero(hit)
    genes = rng.integers(0, l_n, size=kk.size)
    pops[kk, bottom[bb], genes] += truncated_cauchy(rng, config.mutation_scale, kk.size, cut=config.cauchy_cut)
    return pops


class ESP:
    """Enforced Sub-Populations with delta coding, driven by ask/tell (see the module docstring).

    Args:
        config: The parameters; :class:`ESP` holds nothing else.
    """

    def __init__(self, config: ESPConfig):
        if not isinstance(config, ESPConfig):
            raise ValueError(f"config must be an ESPConfig, got {type(config).__name__}")
        self._config = config

    @property
    def config(self) -> ESPConfig:
        """The parameters."""
        return self._config

    # ----------------------------------------------------------------------------------------------- state helpers

    @staticmethod
    def _generator(state: ESPState) -> np.random.Generator:
        bit_generator = np.random.PCG64()
        bit_generator.state = copy.deepcopy(state.rng_state)
        return np.random.Generator(bit_generator)

    @staticmethod
    def _store(state: ESPState, rng: np.random.Generator) -> None:
        # A JSON round trip turns numpy scalars into plain ints, so saved and in-memory states compare equal.
        state.rng_state = json.loads(json.dumps(rng.bit_generator.state))

    def _score(self, fitness: np.ndarray | float) -> np.ndarray:
        """Fitness to a maximisation score."""
        return -np.asarray(fitness, dtype=np.float64) if self._config.minimize else np.asarray(fitness, np.float64)

    def _check(self, state: ESPState) -> None:
        c = self._config
        if not isinstance(state, ESPState):
            raise ValueError(f"state must be an ESPState, got {type(state).__name__}")
        if (state.n_inputs, state.n_outputs, state.subpop_size) != (c.n_inputs, c.n_outputs, c.subpop_size):
            raise ValueError(
                f"state (n_inputs={state.n_inputs}, n_outputs={state.n_outputs}, subpop_size={state.subpop_size}) "
                f"does not match the config ({c.n_inputs}, {c.n_outputs}, {c.subpop_size})"
            )
        if (state.phi_subpop is not None) != c.evolve_output_bias:
            raise ValueError("state and config disagree on evolve_output_bias")
        if state.extra_genes != c.extra_genes or (state.extra_subpop is not None and c.extra_genes == 0):
            raise ValueError(f"state has extra_genes={state.extra_genes} but the config extra_genes={c.extra_genes}")
        if not c.adapt_size and state.n_hidden != c.n_hidden:
            raise ValueError(f"state has n_hidden={state.n_hidden} but the config n_hidden={c.n_hidden}")

    def _random_neurons(self, rng: np.random.Generator, size: tuple[int, ...]) -> np.ndarray:
        r = self._config.init_range
        return rng.uniform(-r, r, size=size)

    # ------------------------------------------------------------------------------------------------------ public

    def init(self, rng: np.random.Generator | int) -> ESPState:
        """A fresh state with random subpopulations.

        Args:
            rng: An integer seed, or a ``numpy.random.Generator`` from which one draw seeds the run's own PCG64
                stream (so the run does not share a stream with the caller).

        Returns:
            The initial state (generation 0, nothing pending).
        """
        if isinstance(rng, np.random.Generator):
            rng = np.random.default_rng(rng.integers(0, 2**32, size=4, dtype=np.uint64))
        elif _is_int(rng):
            rng = np.random.default_rng(int(rng))
        else:
            raise ValueError(f"rng must be a numpy.random.Generator or an int seed, got {type(rng).__name__}")
        c = self._config
        shape = c.shape
        subpops = self._random_neurons(rng, (c.n_hidden, c.subpop_size, shape.chromosome_size))
        phi = self._random_neurons(rng, (c.subpop_size, c.n_outputs)) if c.evolve_output_bias else None
        # Drawn last and only when there are extra genes, so that a run without them is what it was before.
        extra = self._random_neurons(rng, (c.subpop_size, c.extra_genes)) if c.extra_genes else None
        n_sub = c.n_hidden + (1 if c.evolve_output_bias else 0) + (1 if c.extra_genes else 0)
        state = ESPState(
            n_inputs=c.n_inputs,
            n_hidden=c.n_hidden,
            n_outputs=c.n_outputs,
            subpops=subpops,
            phi_subpop=phi,
            fitness_sum=np.zeros((n_sub, c.subpop_size)),
            fitness_count=np.zeros((n_sub, c.subpop_size), dtype=np.int64),
            best_genome=None,
            best_fitness=math.nan,
            best_n_hidden=0,
            centre_genome=None,
            generation=0,
            evaluations=0,
            stagnant_generations=0,
            stagnations_without_improvement=0,
            bursts=0,
            evaluations_to_target=None,
            rng_state={},
            extra_subpop=extra,
        )
        self._store(state, rng)
        return state

    def _compose(self, state: ESPState, composition: np.ndarray) -> np.ndarray:
        h_n = state.n_hidden
        n = composition.shape[0]
        hidden = state.subpops[np.arange(h_n)[None, :], composition[:, :h_n]]  # [N, H, C]
        if state.phi_subpop is None:
            phi = np.zeros((n, state.n_outputs))
        else:
            phi = state.phi_subpop[composition[:, h_n]]
        parts = [hidden.reshape(n, -1), phi]
        if state.extra_subpop is not None:
            parts.append(state.extra_subpop[composition[:, -1]])  # the extra subpopulation is the last column
        return np.concatenate(parts, axis=1)

    def _pending_genomes(self, state: ESPState) -> np.ndarray:
        if state.pending_kind == "lesion":
            net, tail = self.split(state.centre_genome, state.shape)
            return np.stack([np.concatenate([lesion_genome(net, state.shape, j), tail]) for j in range(state.n_hidden)])
        return self._compose(state, state.pending_composition)

    def split(self, genomes: np.ndarray, shape: NetworkShape) -> tuple[np.ndarray, np.ndarray]:
        """Splits genomes as asked (or ``best_genome``) into the network part and the extra genes.

        Args:
            genomes: float64 [N, G + E] or one genome [G + E], with ``G = shape.genome_size`` and ``E`` the
                config's ``extra_genes``.
            shape: The network shape of the genomes (``state.shape`` for asked genomes, ``state.best_shape`` for
                the best one).

        Returns:
            ``(network, extra)``: copies of shape [N, G] and [N, E] (or [G] and [E] for one genome); ``extra`` is
            empty when ``E == 0``.
        """
        g, e = shape.genome_size, self._config.extra_genes
        arr = np.asarray(genomes, dtype=np.float64)
        if arr.ndim not in (1, 2) or arr.shape[-1] != g + e:
            raise ValueError(
                f"genomes must have shape [N, {g + e}] or [{g + e}] (G={g} network genes for {shape} + E={e} extra "
                f"genes), got {arr.shape}"
            )
        return arr[..., :g].copy(), arr[..., g:].copy()

    def ask(self, state: ESPState) -> tuple[np.ndarray, ESPState]:
        """The genomes to evaluate next.

        Normally a generation of ``subpop_size * trials`` networks; after a :meth:`tell` that reported
        ``lesion_pending``, the ``n_hidden`` lesioned copies of the best network (unit ``j`` silenced in row ``j``).
        Calling ask again before tell returns the same genomes.

        Args:
            state: The current state.

        Returns:
            ``(genomes, state)``: float64 [n_networks, G + E]: the genome in the layout of
            :mod:`warp_animats.network` for ``state.shape`` (``G`` genes) followed by the ``E`` extra genes
            (``ESPConfig.extra_genes``; see :meth:`split`), and the new state.
        """
        self._check(state)
        if state.pending_kind is not None:
            return self._pending_genomes(state), state.copy()
        state = state.copy()
        rng = self._generator(state)
        c = self._config
        n_sub = state.fitness_sum.shape[0]
        # `trials` random permutations per subpopulation laid end to end: every neuron is in exactly `trials` nets.
        perms = np.argsort(rng.random((n_sub, c.trials, c.subpop_size)), axis=2, kind="stable")
        state.pending_composition = perms.reshape(n_sub, -1).T.astype(np.int64).copy()
        state.pending_kind = "generation"
        self._store(state, rng)
        return self._compose(state, state.pending_composition), state

    def _record(self, state: ESPState, genomes: np.ndarray, raw: np.ndarray, score: np.ndarray) -> bool:
        """Updates the best network and the target bookkeeping; returns whether the best fitness improved."""
        finite = np.isfinite(raw)
        improved = False
        if finite.any():
            masked = np.where(finite, score, -np.inf)
            i = int(np.argmax(masked))
            if state.best_genome is None or masked[i] > self._score(state.best_fitness):
                state.best_genome = genomes[i].copy()
                state.best_fitness = float(raw[i])
                state.best_n_hidden = state.n_hidden
                state.centre_genome = genomes[i].copy()
                improved = True
            target = self._config.target_fitness
            if target is not None and state.evaluations_to_target is None:
                reached = np.nonzero(finite & (score >= self._score(target)))[0]
                if reached.size:
                    state.evaluations_to_target = state.evaluations + int(reached[0]) + 1
        state.evaluations += raw.size
        return improved

    def _burst(self, state: ESPState, rng: np.random.Generator, *, skip_last: bool = False) -> None:
        """Delta coding: subpopulation ``i`` becomes neuron ``i`` of the centre network plus Cauchy noise."""
        c = self._config
        shape = state.shape
        net, tail = self.split(state.centre_genome, shape)
        chrom, phi = _chromosomes(net, shape)
        n_burst = state.n_hidden - (1 if skip_last else 0)  # a just-added subpopulation stays random
        noise = truncated_cauchy(rng, c.burst_scale, (n_burst, c.subpop_size, shape.chromosome_size), cut=c.cauchy_cut)
        state.subpops[:n_burst] = chrom[:n_burst, None, :] + noise
        if state.phi_subpop is not None:
            noise = truncated_cauchy(rng, c.burst_scale, state.phi_subpop.shape, cut=c.cauchy_cut)
            state.phi_subpop = phi[None, :] + noise
        if state.extra_subpop is not None:
            noise = truncated_cauchy(rng, c.burst_scale, state.extra_subpop.shape, cut=c.cauchy_cut)
            state.extra_subpop = tail[None, :] + noise
        state.bursts += 1
        state.stagnant_generations = 0

    def _resize_accumulators(self, state: ESPState) -> None:
        n_sub = state.n_hidden + (0 if state.phi_subpop is None else 1) + (0 if state.extra_subpop is None else 1)
        state.fitness_sum = np.zeros((n_sub, state.subpop_size))
        state.fitness_count = np.zeros((n_sub, state.subpop_size), dtype=np.int64)

    def _remove_unit(self, state: ESPState, unit: int) -> None:
        i_n = state.n_inputs
        net, tail = self.split(state.centre_genome, state.shape)
        state.centre_genome = np.concatenate([remove_hidden_unit(net, state.shape, unit), tail])
        state.subpops = np.delete(np.delete(state.subpops, unit, axis=0), i_n + unit, axis=2)
        state.n_hidden -= 1
        self._resize_accumulators(state)

    def _add_unit(self, state: ESPState, rng: np.random.Generator) -> None:
        i_n, h_n = state.n_inputs, state.n_hidden
        net, tail = self.split(state.centre_genome, state.shape)
        state.centre_genome = np.concatenate([add_hidden_unit(net, state.shape), tail])
        grown = np.insert(state.subpops, i_n + h_n, 0.0, axis=2)
        new = self._random_neurons(rng, (1, state.subpop_size, grown.shape[2]))
        state.subpops = np.concatenate([grown, new], axis=0)
        state.n_hidden += 1
        self._resize_accumulators(state)

    def tell(self, state: ESPState, fitness: np.ndarray) -> tuple[ESPState, ESPInfo]:
        """Reports the fitness of the genomes of the last :meth:`ask` and evolves.

        Args:
            state: The state returned by the last :meth:`ask`.
            fitness: One fitness per asked genome, shape [n_networks]; NaN/inf count as the worst.

        Returns:
            ``(state, info)``.
        """
        self._check(state)
        if state.pending_kind is None:
            raise ValueError("tell() needs the state returned by ask(): no genomes are pending")
        n = state.pending_composition.shape[0] if state.pending_kind == "generation" else state.n_hidden
        try:
            raw = np.asarray(fitness, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise ValueError(f"fitness must be numeric with shape ({n},): {err}") from err
        if raw.shape != (n,):
            raise ValueError(f"fitness must have shape ({n},) (one value per asked genome), got {raw.shape}")
        genomes = self._pending_genomes(state)
        state = state.copy()
        rng = self._generator(state)
        c = self._config
        finite = np.isfinite(raw)
        score = self._score(raw)
        # For credit a NaN/inf network counts as the worst finite one of the round (0 if there is none).
        credit = np.where(finite, score, np.min(score[finite]) if finite.any() else 0.0)
        improved = self._record(state, genomes, raw, score)
        kind = state.pending_kind
        delta = False
        size_change = None
        lesion_pending = False

        if kind == "generation":
            comp = state.pending_composition
            n_sub, p_n = state.fitness_sum.shape
            flat = (np.arange(n_sub)[None, :] * p_n + comp).ravel()
            state.fitness_sum = np.bincount(flat, weights=np.repeat(credit, n_sub), minlength=n_sub * p_n).reshape(
                n_sub, p_n
            )
            state.fitness_count = np.bincount(flat, minlength=n_sub * p_n).reshape(n_sub, p_n).astype(np.int64)
            state.generation += 1
            if improved:
                state.stagnant_generations = 0
                state.stagnations_without_improvement = 0
            else:
                state.stagnant_generations += 1
            # Delta coding needs a best network to centre on; before any finite fitness there is none.
            if state.stagnant_generations >= c.stagnation and state.centre_genome is not None:
                state.stagnations_without_improvement += 1
                if c.adapt_size and state.stagnations_without_improvement >= 2:
                    state.stagnations_without_improvement = 0
                    if state.n_hidden >= 2:
                        lesion_pending = True  # the next ask is the lesion round; it ends with the burst
                        state.stagnant_generations = 0
                    else:
                        self._add_unit(state, rng)
                        size_change = "added"
                        self._burst(state, rng, skip_last=True)
                        delta = True
                else:
                    self._burst(state, rng)
                    delta = True
            else:
                with np.errstate(invalid="ignore", divide="ignore"):
                    mean = state.fitness_sum / state.fitness_count
                neuron_fitness = np.where(state.fitness_count > 0, mean, -np.inf)
                h_n = state.n_hidden
                state.subpops = _recombine(state.subpops, neuron_fitness[:h_n], rng, c)
                if state.phi_subpop is not None:
                    state.phi_subpop = _recombine(state.phi_subpop[None], neuron_fitness[h_n : h_n + 1], rng, c)[0]
                if state.extra_subpop is not None:
                    state.extra_subpop = _recombine(state.extra_subpop[None], neuron_fitness[-1:], rng, c)[0]
        else:  # lesion round: unit j was silenced in genome j
            if improved:
                state.stagnations_without_improvement = 0
            best = state.best_fitness
            keeps = [
                keeps_fitness(float(raw[j]), best, fraction=c.lesion_threshold, minimize=c.minimize) for j in range(n)
            ]
            if any(keeps):
                candidates = np.where(keeps, score, -np.inf)
                unit = int(np.argmax(candidates))  # the least useful unit; ties go to the lowest index
                self._remove_unit(state, unit)
                size_change = f"removed {unit}"
                self._burst(state, rng)
            else:
                self._add_unit(state, rng)
                size_change = "added"
                self._burst(state, rng, skip_last=True)
            delta = True
            state.stagnant_generations = 0

        state.pending_composition = None
        state.pending_kind = "lesion" if lesion_pending else None
        self._store(state, rng)
        fin = raw[finite]
        if fin.size:
            best_now, worst_now = (fin.min(), fin.max()) if c.minimize else (fin.max(), fin.min())
            mean_now = float(fin.mean())
        else:
            best_now = worst_now = mean_now = math.nan
        info = ESPInfo(
            kind=kind,
            generation=state.generation,
            evaluations=state.evaluations,
            evaluations_this_step=n,
            best=float(best_now),
            mean=mean_now,
            worst=float(worst_now),
            n_nonfinite=int(n - finite.sum()),
            best_so_far=state.best_fitness,
            improved=improved,
            delta_coding=delta,
            lesion_pending=lesion_pending,
            size_change=size_change,
            n_hidden=state.n_hidden,
            solved=state.solved,
        )
        return state, info

    def best(self, state: ESPState) -> tuple[np.ndarray, float]:
        """The best network ever found.

        Args:
            state: The state.

        Returns:
            ``(genome, fitness)``; the genome's layout has ``state.best_n_hidden`` hidden units
            (``state.best_shape``), followed by the extra genes (see :meth:`split`).
        """
        if state.best_genome is None:
            raise ValueError("no network with a finite fitness has been told yet")
        return state.best_genome.copy(), state.best_fitness

    def should_stop(self, state: ESPState) -> bool:
        """Whether the run is over: the target fitness was reached or ``max_generations`` generations are done."""
        c = self._config
        return state.solved or (c.max_generations is not None and state.generation >= c.max_generations)

    def run(
        self,
        evaluate: Callable[[np.ndarray, NetworkShape], np.ndarray],
        rng: np.random.Generator | int | ESPState,
        *,
        max_evaluations: int | None = None,
        callback: Callable[[ESPState, ESPInfo], Any] | None = None,
    ) -> tuple[ESPState, list[ESPInfo]]:
        """Runs ask/evaluate/tell until :meth:`should_stop` or ``max_evaluations`` is reached.

        Args:
            evaluate: Maps ``(genomes, shape)`` to fitness [N]: the full genomes [N, G + E], the network genome
                in the layout of ``shape``, the current network shape (which changes with ``adapt_size``), followed
                by the ``E`` extra genes (``ESPConfig.extra_genes``; :meth:`split` separates them).
            rng: Seed or generator for a new run, or a state to continue.
            max_evaluations: Stop once this many fitness values have been told (checked between tells).
            callback: Called with ``(state, info)`` after every tell.

        Returns:
            ``(state, infos)``.
        """
        c = self._config
        if max_evaluations is None and c.max_generations is None and c.target_fitness is None:
            raise ValueError("run() needs max_evaluations, or max_generations or target_fitness in the config")
        state = rng if isinstance(rng, ESPState) else self.init(rng)
        infos: list[ESPInfo] = []
        while not self.should_stop(state) and (max_evaluations is None or state.evaluations < max_evaluations):
            genomes, state = self.ask(state)
            state, info = self.tell(state, evaluate(genomes, state.shape))
            infos.append(info)
            if callback is not None:
                callback(state, info)
        return state, infos

    def save_state(self, state: ESPState, path: str | os.PathLike) -> None:
        """Same as ``state.save(path)``."""
        state.save(path)

    def load_state(self, path: str | os.PathLike) -> ESPState:
        """``ESPState.load(path)``, checked against this optimizer's config."""
        state = ESPState.load(path)
        self._check(state)
        return state
