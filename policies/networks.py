"""Actor and twin critics (paper sec. 3, layers 64-128-256-128), and the population as stacked flat weights.

Dimensions come from the observation spec (`obs_dim`, `action_dim`), never from an env object. Every
population member has the same layout as `Actor`, so a population is one tensor `[K, P]` of flat parameter
vectors; `stacked_actor_forward` runs all K actors at once with batched matmuls (one `baddbmm` per layer).

Flying an actor (rollouts, evaluation, the bridge) goes through `RowwiseForward`, which makes a row's action a
function of that row and its actor alone, whatever else shares the batch: see its docstring.
"""

from __future__ import annotations

import weakref

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

HIDDEN = (64, 128, 256, 128)  # paper sec. 3 (the paper prints 258 for the critic: a typo for 256)


def _mlp(in_dim: int, hidden: tuple[int, ...], out_dim: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    last = in_dim
    for width in hidden:
        layers += [nn.Linear(last, width), nn.ReLU()]
        last = width
    layers.append(nn.Linear(last, out_dim))
    return nn.Sequential(*layers)


def init_module_(module: nn.Module, generator: torch.Generator) -> None:
    """PyTorch's default Linear init (Kaiming-uniform weights, fan-in bias), drawn from `generator`."""
    for layer in module.modules():
        if isinstance(layer, nn.Linear):
            nn.init.kaiming_uniform_(layer.weight, a=5 ** 0.5, generator=generator)
            bound = 1.0 / layer.in_features ** 0.5
            nn.init.uniform_(layer.bias, -bound, bound, generator=generator)


class Actor(nn.Module):
    """Deterministic policy mu(s): obs [..., obs_dim] -> tanh action [..., action_dim] in [-1, 1]."""

    def __init__(self, obs_dim: int, action_dim: int, generator: torch.Generator | None = None):
        super().__init__()
        self.obs_dim, self.action_dim = obs_dim, action_dim
        self.net = _mlp(obs_dim, HIDDEN, action_dim)
        if generator is not None:
            init_module_(self, generator)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.net(obs))


class TwinCritic(nn.Module):
    """Two independent Q(s, a) networks (TD3's clipped double Q): returns (q1, q2), each [...]."""

    def __init__(self, obs_dim: int, action_dim: int, generator: torch.Generator | None = None):
        super().__init__()
        self.q1 = _mlp(obs_dim + action_dim, HIDDEN, 1)
        self.q2 = _mlp(obs_dim + action_dim, HIDDEN, 1)
        if generator is not None:
            init_module_(self, generator)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.cat([obs, action], dim=-1)
        return self.q1(x).squeeze(-1), self.q2(x).squeeze(-1)

    def q1_value(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.q1(torch.cat([obs, action], dim=-1)).squeeze(-1)


@dataclass(frozen=True)
class ActorLayout:
    """Where each layer's weight [out, in] and bias [out] sit in a flat actor parameter vector."""

    obs_dim: int
    action_dim: int

    @property
    def sizes(self) -> list[tuple[int, int]]:
        """(in, out) per linear layer."""
        dims = [self.obs_dim, *HIDDEN, self.action_dim]
        return list(zip(dims[:-1], dims[1:]))

    @property
    def n_params(self) -> int:
        return sum(i * o + o for i, o in self.sizes)

    def slices(self) -> list[tuple[slice, slice]]:
        """(weight slice, bias slice) per layer, in `parameters_to_vector(Actor.parameters())` order."""
        out, offset = [], 0
        for i, o in self.sizes:
            w = slice(offset, offset + i * o)
            b = slice(w.stop, w.stop + o)
            out.append((w, b))
            offset = b.stop
        return out

    def neuron_ids(self) -> torch.Tensor:
        """[P] int64: a global id of the output neuron each parameter feeds (for neuron-wise crossover)."""
        ids = torch.empty(self.n_params, dtype=torch.int64)
        base = 0
        for (w, b), (i, o) in zip(self.slices(), self.sizes):
            ids[w] = (base + torch.arange(o)).repeat_interleave(i)
            ids[b] = base + torch.arange(o)
            base += o
        return ids

    @property
    def n_neurons(self) -> int:
        return sum(o for _, o in self.sizes)


def actor_to_flat(actor: Actor) -> torch.Tensor:
    """[P] copy of the actor's parameters."""
    return torch.nn.utils.parameters_to_vector(actor.parameters()).detach().clone()


def flat_to_actor_(flat: torch.Tensor, actor: Actor) -> Actor:
    """Write a [P] vector into the actor's parameters (in place); returns the actor."""
    with torch.no_grad():
        torch.nn.utils.vector_to_parameters(flat.detach().clone(), actor.parameters())
    return actor


def unflatten(flat: torch.Tensor, layout: ActorLayout) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """Per layer (weight transposed [K, in, out], bias [K, 1, out]) views of flat [K, P] (differentiable)."""
    k = flat.shape[0]
    return [(flat[:, ws].reshape(k, o, i).transpose(1, 2), flat[:, bs].unsqueeze(1))
            for (ws, bs), (i, o) in zip(layout.slices(), layout.sizes)]


def stacked_layers_forward(layers: list[tuple[torch.Tensor, torch.Tensor]], obs: torch.Tensor) -> torch.Tensor:
    """K actors given as `unflatten` layers: obs [K, N, obs_dim] -> tanh actions [K, N, action_dim]."""
    x = obs
    last = len(layers) - 1
    for n, (weight_t, bias) in enumerate(layers):
        x = torch.baddbmm(bias, x, weight_t)
        x = torch.tanh(x) if n == last else torch.relu(x)
    return x


def stacked_actor_forward(flat: torch.Tensor, obs: torch.Tensor, layout: ActorLayout) -> torch.Tensor:
    """K actors at once: flat [K, P], obs [K, N, obs_dim] -> tanh actions [K, N, action_dim].

    Equal to running `Actor` k on obs[k] for every k; differentiable with respect to `flat`. One batched matmul
    per layer: measured faster than `torch.func.vmap(functional_call)` and than a loop over the K actors.
    """
    return stacked_layers_forward(unflatten(flat, layout), obs)


ROWS_PER_GEMM = 16
"""Rows of every matrix product `RowwiseForward` computes (the last chunk of an actor's rows padded with zeros)."""


class RowwiseForward:
    """tanh actions of observation rows [N, obs_dim], row n flown by actor `row_actor[n]` of K stacked actors
    (`unflatten` layers); rows whose actor is outside 0..K-1 get zeros.

    Batch invariance by construction: a GEMM library picks its kernel, blocking and summation order from the
    matrix shape (MKL rounds a product over 7 rows unlike the same rows inside 36), so a row's result through
    `nn.Linear` depends on how many other rows share the call. Here every row goes through products of one fixed
    shape: an actor's rows are cut into chunks of `ROWS_PER_GEMM` (the last padded with zeros), and each layer is
    one `baddbmm` over those chunks, a [ROWS_PER_GEMM, in] x [in, out] product per chunk. Which chunk a row lands
    in, at what position, next to which rows, and how many chunks there are does not change its arithmetic
    (tests/policies/test_batch_invariance.py). The layout is fixed per instance (`row_actor`); call it every step.
    """

    def __init__(self, layers: list[tuple[torch.Tensor, torch.Tensor]], row_actor: np.ndarray):
        row_actor = np.asarray(row_actor, np.int64)
        n_actors = layers[0][0].shape[0]
        self.n_rows, self.out_dim = len(row_actor), layers[-1][0].shape[2]
        self.in_dim = layers[0][0].shape[1]
        rows, chunk_actor = [], []
        for k in np.unique(row_actor[(row_actor >= 0) & (row_actor < n_actors)]):
            own = np.flatnonzero(row_actor == k)
            rows.append(own)
            chunk_actor += [int(k)] * -(-len(own) // ROWS_PER_GEMM)
        self.rows = torch.from_numpy(np.concatenate(rows) if rows else np.zeros(0, np.int64))
        # slot of each flown row in the [n_chunks * ROWS_PER_GEMM] padded block, actor by actor
        slots, start = [], 0
        for own in rows:
            slots.append(start + np.arange(len(own)))
            start += -(-len(own) // ROWS_PER_GEMM) * ROWS_PER_GEMM
        self.slots = torch.from_numpy(np.concatenate(slots) if slots else np.zeros(0, np.int64))
        self.n_chunks = len(chunk_actor)
        index = torch.tensor(chunk_actor, dtype=torch.int64)
        # every chunk's weight is a contiguous [in, out] matrix, so every product has one memory layout too
        if n_actors == 1:      # one actor: stride-0 views over one copy, not a copy per chunk
            self.layers = [(w[0].contiguous().expand(self.n_chunks, -1, -1),
                            b[0].contiguous().expand(self.n_chunks, -1, -1)) for w, b in layers]
        else:
            self.layers = [(w[index].contiguous(), b[index].contiguous()) for w, b in layers]

    def __call__(self, obs: np.ndarray | torch.Tensor) -> np.ndarray:
        """obs [N, obs_dim] float32 -> [N, action_dim] float32 tanh actions."""
        out = torch.zeros(self.n_rows, self.out_dim)
        if self.n_chunks:
            obs = torch.as_tensor(obs, dtype=torch.float32)
            x = torch.zeros(self.n_chunks * ROWS_PER_GEMM, self.in_dim)
            x[self.slots] = obs[self.rows]
            with torch.no_grad():
                y = stacked_layers_forward(self.layers, x.view(self.n_chunks, ROWS_PER_GEMM, self.in_dim))
            out[self.rows] = y.reshape(-1, self.out_dim)[self.slots]
        return out.numpy()


def actor_layers(actor: Actor) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """The `unflatten` layers (K = 1) of an `Actor`'s current weights (a copy)."""
    return unflatten(actor_to_flat(actor)[None], ActorLayout(actor.obs_dim, actor.action_dim))


_LAYERS_CACHE: "weakref.WeakKeyDictionary[Actor, tuple[tuple[int, ...], list]]" = weakref.WeakKeyDictionary()


def _cached_layers(actor: Actor) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """`actor_layers`, copied again only after the actor's weights change (each parameter's in-place version
    counter): an actor flown every tick (eval, the bridge) is not copied every tick."""
    versions = tuple(p._version for p in actor.parameters()) + tuple(id(p) for p in actor.parameters())
    hit = _LAYERS_CACHE.get(actor)
    if hit is None or hit[0] != versions:
        hit = _LAYERS_CACHE[actor] = (versions, actor_layers(actor))
    return hit[1]


def rowwise_actor(actor: Actor, obs: np.ndarray) -> np.ndarray:
    """`actor` on every row of obs [N, obs_dim] through `RowwiseForward`: each row's action independent of N."""
    return RowwiseForward(_cached_layers(actor), np.zeros(len(obs), np.int64))(obs)
