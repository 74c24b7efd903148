"""Sensitivity-scaled (stable) mutation, crossover and selection."""

import numpy as np
import torch

from policies.evolution import EvoConfig, crossover, evolve, sensitivity, stable_mutate
from policies.networks import Actor, ActorLayout, actor_to_flat, flat_to_actor_, stacked_actor_forward
from policies.replay import GeneticMemory

LAYOUT = ActorLayout(4, 2)


def population(k, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.stack([actor_to_flat(Actor(4, 2, g)) for _ in range(k)])


def test_stacked_forward_equals_each_actor():
    pop = population(3)
    obs = torch.randn(3, 5, 4)
    out = stacked_actor_forward(pop, obs, LAYOUT)
    for k in range(3):
        actor = flat_to_actor_(pop[k], Actor(4, 2))
        assert torch.allclose(out[k], actor(obs[k]), atol=1e-6)


def test_sensitivity_is_the_norm_of_the_mean_action_gradient():
    pop = population(1)
    states = torch.randn(1, 16, 4)
    s = sensitivity(pop, states, LAYOUT, floor=0.0)
    actor = flat_to_actor_(pop[0], Actor(4, 2))
    grads = []
    for k in range(2):
        actor.zero_grad()
        actor(states[0])[:, k].mean().backward()
        grads.append(torch.cat([p.grad.flatten() for p in actor.parameters()]))
    raw = torch.sqrt(grads[0] ** 2 + grads[1] ** 2)
    assert torch.allclose(s[0], raw / raw.mean(), atol=1e-5)
    assert abs(float(s.mean()) - 1.0) < 1e-5
    # The mean over states makes it independent of the batch size.
    assert torch.allclose(sensitivity(pop, states.repeat(1, 3, 1), LAYOUT, 0.0), s, atol=1e-5)


def test_a_weight_with_a_large_effect_moves_less():
    pop = population(1)
    states = torch.randn(1, 64, 4, generator=torch.Generator().manual_seed(11))
    s = sensitivity(pop, states, LAYOUT, floor=0.1)
    g = torch.Generator().manual_seed(5)
    delta = stable_mutate(pop, s, 0.01, g) - pop
    x = torch.randn(pop.shape, generator=torch.Generator().manual_seed(5)) * 0.01
    # theta += x / s; compared on delta itself, whose float32 rounding (~1e-8 at |theta| ~ 0.1) a large s would
    # magnify if the comparison were made on delta * s.
    assert torch.allclose(delta, x / s, rtol=1e-4, atol=1e-7)
    hi, lo = int(s[0].argmax()), int(s[0].argmin())
    assert s[0, hi] > 10 * s[0, lo] and float(s.min()) >= 0.1 - 1e-7
    assert abs(delta[0, hi] / x[0, hi]) < abs(delta[0, lo] / x[0, lo])
    # Actions that depend on no weight (all-zero network: ReLUs dead) fall back to a plain Gaussian step.
    saturated = torch.zeros_like(pop)
    saturated[0, LAYOUT.slices()[-1][1]] = 100.0                  # tanh(100): no weight moves the actions
    assert torch.equal(sensitivity(saturated, torch.randn(1, 8, 4), LAYOUT, floor=0.05), torch.ones_like(pop))


def test_stable_mutation_step_is_scaled_to_the_action_change():
    from policies.evolution import scale_step
    pop = population(2, seed=4)
    states = torch.randn(2, 256, 4)
    s = sensitivity(pop, states, LAYOUT, floor=0.25)
    mutated = scale_step(pop, stable_mutate(pop, s, 1.0, torch.Generator().manual_seed(0)), states, LAYOUT, 0.01)
    change = stacked_actor_forward(mutated, states, LAYOUT) - stacked_actor_forward(pop, states, LAYOUT)
    rms = change.pow(2).mean(dim=(1, 2)).sqrt()
    assert ((rms > 0.007) & (rms < 0.015)).all()             # piecewise-linear actions: near, not exact


def test_scale_step_keeps_the_unscaled_step_when_the_actions_barely_move():
    from policies.evolution import MAX_SCALED_STEP, scale_step
    # a zero last layer (a residual run's start) that the step hardly leaves: the actions move by ~1e-10, and
    # scaling the step up to the target change grew weights to hundreds (in a training run: to 1e11, then NaN)
    pop = population(2, seed=5)
    w_last, b_last = LAYOUT.slices()[-1]
    pop[:, w_last] = 0.0
    pop[:, b_last] = 0.0
    step = 1e-3 * torch.randn(pop.shape, generator=torch.Generator().manual_seed(1))
    step[:, w_last] *= 1e-5
    step[:, b_last] = 0.0
    mutated = scale_step(pop, pop + step, torch.randn(2, 64, 4), LAYOUT, 0.05)
    assert torch.isfinite(mutated).all() and (mutated - pop).abs().max() < MAX_SCALED_STEP
    assert torch.allclose(mutated, pop + step)


def test_crossover_takes_each_neuron_from_one_parent():
    a, b = population(2)
    child = crossover(a, b, LAYOUT, torch.Generator().manual_seed(0))
    ids = LAYOUT.neuron_ids()
    from_a = child == a
    for neuron in range(LAYOUT.n_neurons):
        sel = ids == neuron
        assert from_a[sel].all() or (child[sel] == b[sel]).all()
    assert 0 < from_a.float().mean() < 1
    assert torch.equal(crossover(a, a, LAYOUT, torch.Generator()), a)


def test_evolve_keeps_the_elite_and_sorts_memory():
    for mmd, stable in [(True, True), (False, False)]:
        cfg = EvoConfig(population_size=6, n_elite=1, mmd=mmd, stable_mutation=stable, memory_capacity=32)
        pop = population(6, seed=3)
        memory = GeneticMemory(6, 32, 4)
        for k in range(6):
            memory.add(k, np.full((5, 4), k, np.float32))
        fitness = np.array([1.0, 5.0, 3.0, -2.0, 4.0, 0.0])
        new, grad_rows = evolve(pop, fitness, cfg, LAYOUT, memory, np.random.default_rng(0),
                                torch.Generator().manual_seed(0))
        assert torch.equal(new[0], pop[1])                      # the elite survives unchanged
        assert memory.states[0, 0, 0] == 1                      # and keeps its genetic memory
        changed = [not torch.equal(new[r], pop[i]) for r, i in enumerate([1, 4, 2, 0, 5, 3])]
        assert changed[1] and changed[2]                        # top half: crossover + mutation
        if mmd:
            assert list(grad_rows) == [3, 4, 5]                 # bottom half left to the MMD gradient
            assert torch.equal(new[3], pop[0]) and torch.equal(new[5], pop[3])
        else:
            assert len(grad_rows) == 0 and all(changed[1:])
        # Children inherit a top-half parent's memory.
        assert set(memory.states[1:3, 0, 0].tolist()) <= {1.0, 4.0, 2.0}
