"""The genetic algorithm of GA-TD3 / GM-TD3 on a population of flat actor vectors [K, P].

Selection by rank, the elite kept unchanged, neuron-wise uniform crossover, and two mutation operators:
plain Gaussian (`theta += x`) and the stable mutation of the paper (eq. 11-12): the sensitivity of the actions
to every weight over N_M states from the individual's genetic memory, `theta += x / s`, with s normalised by its
mean over the weights and the step rescaled so the child's actions on those states move by a fixed RMS
(`scale_step`; both not in the paper, measured necessary: see `sensitivity`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from policies.networks import ActorLayout, stacked_actor_forward
from policies.replay import GeneticMemory


@dataclass(frozen=True)
class EvoConfig:
    population_size: int = 8           # not in the paper: K
    n_elite: int = 1                   # not in the paper: individuals copied unchanged
    tournament_size: int = 3           # not in the paper
    stable_mutation: bool = True       # GM-TD3: eq. 11-12; False gives plain Gaussian mutation (GA-TD3)
    mutation_sigma: float = 0.01       # not in the paper: x ~ N(0, sigma) of the plain Gaussian mutation
    stable_mutation_sigma: float = 0.02  # not in the paper: RMS action change (tanh units) of a stable mutation
    sensitivity_samples: int = 256     # not in the paper: N_M
    sensitivity_floor: float = 0.25    # not in the paper: the mean-normalised s is clipped below at this
    memory_capacity: int = 2048        # not in the paper: states per genetic memory
    mmd: bool = True                   # GM-TD3: the bottom half is trained on Q + beta MMD^2 (eq. 10)
    mmd_beta: float = 0.1              # not in the paper: beta (the Q term is scaled by 1/mean|Q|, see trainer)
    mmd_kernel_sigma: float = 0.5      # not in the paper: Gaussian kernel width (tanh action units)
    mmd_steps: int = 20                # not in the paper: gradient steps per generation for the bottom half
    mmd_batch_size: int = 64           # paper's batch size


def sensitivity(flat: torch.Tensor, states: torch.Tensor, layout: ActorLayout, floor: float) -> torch.Tensor:
    """Eq. 11 per individual, normalised: flat [K, P], states [K, N, obs_dim] -> [K, P].

    s = sqrt(sum_k (mean_i d mu(s_i)_k / d theta)^2), then divided by its mean over the weights and clipped
    below at `floor`. The mean over the N_M states (the paper sums) makes s independent of the batch size; the
    division by its mean over weights makes `x / s` as large as a plain Gaussian step on average, so weights with
    an above-average effect on the actions move less and those with little effect move more, by at most 1/floor.
    Raw sensitivities are tiny (median about 1e-5 at initialisation), so an absolute floor would make nearly every
    step 1/floor times the Gaussian one. An individual whose actions do not depend on any weight (saturated
    tanh) gets s = 1: a plain Gaussian step."""
    theta = flat.detach().clone().requires_grad_(True)
    actions = stacked_actor_forward(theta, states, layout)          # [K, N, A]
    total = torch.zeros_like(theta)
    for k in range(actions.shape[-1]):
        (grad,) = torch.autograd.grad(actions[..., k].mean(-1).sum(), theta, retain_graph=True)
        total += grad.pow(2)
    raw = total.sqrt()
    scale = raw.mean(dim=1, keepdim=True)
    rel = torch.where(scale > 0, raw / scale.clamp_min(torch.finfo(raw.dtype).tiny), torch.ones_like(raw))
    return rel.clamp_min(floor)


def stable_mutate(flat: torch.Tensor, sens: torch.Tensor, sigma: float, generator: torch.Generator) -> torch.Tensor:
    """Eq. 12: theta + x / s, x ~ N(0, sigma). flat, sens [K, P]."""
    return flat + torch.randn(flat.shape, generator=generator) * sigma / sens


MAX_SCALED_STEP = 10.0   # largest weight change `scale_step` may make (weights are O(1)); beyond it the unscaled step is kept


def scale_step(flat: torch.Tensor, mutated: torch.Tensor, states: torch.Tensor, layout: ActorLayout,
               action_rms: float) -> torch.Tensor:
    """Rescale each individual's step `mutated - flat` [K, P] so that its actions on `states` [K, N, obs_dim] move
    by `action_rms` (root mean square, tanh units), to first order. Not in the paper: eq. 12 gives the direction
    and the relative size per weight; this one scalar per child keeps the change of behaviour fixed."""
    with torch.no_grad():
        step = mutated - flat
        base = stacked_actor_forward(flat, states, layout)
        for _ in range(3):  # the actions are piecewise smooth in theta: re-measure at the rescaled step
            change = stacked_actor_forward(flat + step, states, layout) - base
            rms = change.pow(2).mean(dim=(1, 2)).sqrt()
            factor = torch.where(rms > 0, action_rms / rms.clamp_min(1e-12), torch.ones_like(rms))
            step = step * factor[:, None]
        # a child whose actions barely move (saturated tanh, or a zero last layer that the step hardly leaves)
        # would be scaled without bound, to inf or NaN weights: it keeps its unscaled step instead
        sane = torch.isfinite(step).all(dim=1) & (step.abs().amax(dim=1) < MAX_SCALED_STEP)
        step = torch.where(sane[:, None], step, mutated - flat)
        return flat + step


def gaussian_mutate(flat: torch.Tensor, sigma: float, generator: torch.Generator) -> torch.Tensor:
    return flat + torch.randn(flat.shape, generator=generator) * sigma


def crossover(a: torch.Tensor, b: torch.Tensor, layout: ActorLayout, generator: torch.Generator) -> torch.Tensor:
    """Neuron-wise uniform crossover: each neuron's incoming weights and bias from parent a or b (p = 1/2)."""
    pick_a = torch.rand(layout.n_neurons, generator=generator) < 0.5
    return torch.where(pick_a[layout.neuron_ids()], a, b)


def tournament(rng: np.random.Generator, pool: int, size: int) -> int:
    """Index in [0, pool) of the best of `size` ranks drawn at random (rank 0 is the fittest)."""
    return int(rng.integers(0, pool, size=min(size, pool)).min())


def rank_order(fitness: np.ndarray) -> np.ndarray:
    """Row indices fittest first (ties keep their order): how `evolve` sorts the population."""
    return np.argsort(-np.asarray(fitness), kind="stable")


def evolve(pop: torch.Tensor, fitness: np.ndarray, cfg: EvoConfig, layout: ActorLayout, memory: GeneticMemory,
           rng: np.random.Generator, generator: torch.Generator) -> tuple[torch.Tensor, np.ndarray]:
    """One generation of the GA. pop [K, P], fitness [K] -> (new pop sorted elite-first, rows for gradient training).

    Ranks 0..n_elite-1 are kept unchanged; the other ranks of the top half (and, without MMD, the bottom half
    too) become children of two parents from the top half (tournament), crossed over and mutated. With MMD
    the bottom half keeps its weights; the trainer moves it by gradient on eq. 10. The genetic memories follow
    their individuals; a child takes its first parent's memory.
    """
    k = pop.shape[0]
    order = rank_order(fitness)
    parents = pop[torch.from_numpy(order)].clone()
    memory.permute(order)
    top = max(k // 2, cfg.n_elite, 1)
    children = range(cfg.n_elite, top if cfg.mmd else k)
    new = parents.clone()
    first_parent = {}
    for row in children:
        p1, p2 = tournament(rng, top, cfg.tournament_size), tournament(rng, top, cfg.tournament_size)
        new[row] = crossover(parents[p1], parents[p2], layout, generator)
        first_parent[row] = p1
    rows = list(children)
    if rows:
        idx = torch.tensor(rows)
        if cfg.stable_mutation:
            states = np.stack([_memory_states(memory, first_parent[r], rng, cfg.sensitivity_samples, layout)
                               for r in rows])
            states_t = torch.from_numpy(states)
            sens = sensitivity(new[idx], states_t, layout, cfg.sensitivity_floor)
            mutated = stable_mutate(new[idx], sens, 1.0, generator)
            new[idx] = scale_step(new[idx], mutated, states_t, layout, cfg.stable_mutation_sigma)
        else:
            new[idx] = gaussian_mutate(new[idx], cfg.mutation_sigma, generator)
    snapshot = GeneticMemory(1, 1, 1)
    snapshot.load_state_dict(memory.state_dict())
    for row, p1 in first_parent.items():
        memory.states[row], memory.head[row], memory.size[row] = (snapshot.states[p1], snapshot.head[p1],
                                                                  snapshot.size[p1])
    grad_rows = np.arange(top, k) if cfg.mmd else np.arange(0)
    return new, grad_rows


def _memory_states(memory: GeneticMemory, k: int, rng: np.random.Generator, n: int, layout: ActorLayout) -> np.ndarray:
    states = memory.sample(k, rng, n)
    if states is None:  # no experience yet: unit-scale states
        states = rng.standard_normal((n, layout.obs_dim)).astype(np.float32)
    return states.astype(np.float32)
