"""Every removal's effect on every forecast of one scene, computing only what each removal changes.

With a social-attention radius (ModelConfig.social_radius), deleting agent j from the input changes
agent i's encoding only if a chain of social links, one per encoder layer, joins them, and only the
(variant, agent) pairs so joined are decoded. The encoder runs the removals as sparse rows (per layer
only the pairs whose state differs from the factual one, with keys from the factual scene except where
those changed too) or, in small crowds where nearly every pair changes, as the dense masked batch,
which is cheaper there. The result equals the dense masked batch (Forecaster.forward with one
keep-mask per removal) and deleting j's history (test/test_model.py: 1e-9 in float64); it is what
``Predictor.predict`` uses.
"""
from __future__ import annotations

from collections.abc import Iterable
from typing import cast

import torch

from . import frames
from .autobots import PRED, Forecaster, SocialAttention

# The dense masked batch computes every (variant, agent) pair but gathers nothing; the sparse rows skip
# the unchanged pairs at the price of more, smaller operations. Dense is faster while it computes at
# most this many unchanged pairs (bench/bench_predict.py --layouts: crowds of 6 to 30 at three densities).
DENSE_MAX_IDLE_PAIRS = 100


@torch.no_grad()
def removal_effects(model: Forecaster, hist: torch.Tensor, valid: torch.Tensor, merge: bool | None = None,
                    dense: bool | None = None):
    """One scene's forecasts and every removal's effect, computing only what each removal changes.

    hist (1, N, T, 2), valid (1, N, T). Returns world forecasts (N, 12, 2) and effects (N, N),
    [i, j] = mean distance over the 12 steps between i's forecast with and without agent j. Removing
    j changes agent i only if a chain of social links (one per encoder layer, ``social_radius``)
    joins them; every other forecast is the factual one, so its effect is exactly 0 and is not
    decoded. Equal to ``forward`` with one key-masked variant per agent (test/test_model.py).

    Variant 0 is the factual scene (every agent computed), variant j + 1 removes agent j. The encoder
    runs either dense (``Forecaster.encode_inputs`` with one keep-mask per variant) or sparse
    (``_sparse_encoder``: per layer only the changed pairs, as flat rows); ``dense`` forces one or the
    other, by default the dense one where it would compute at most DENSE_MAX_IDLE_PAIRS unchanged
    pairs (small or tight crowds, where gathering rows costs more than it saves). ``merge`` is the
    sparse encoder's (see there). Every choice gives the same results; the decoder always takes just
    the changed pairs.
    """
    inputs = model.inputs(hist, valid)
    x0, pad, geo, links, origin, rot, _ = inputs
    N, dev = x0.shape[1], hist.device
    seen = valid[0].any(-1)
    removed = torch.cat([torch.zeros(1, N, dtype=torch.bool, device=dev), torch.eye(N, dtype=torch.bool,
                                                                                   device=dev)])   # (V, N)
    V = N + 1
    keep = seen[None] & ~removed
    # changes[layer] (V, N): the (variant, agent) states that differ from the factual ones after that
    # layer (variant 0, the factual scene, counts as changed: all of it is computed).
    changes, changed = [], torch.zeros(V, N, dtype=torch.bool, device=dev)
    changed[0] = seen
    for layer in range(len(model.social)):
        reach = (links[layer][0].any(1) & ~torch.eye(N, dtype=torch.bool, device=dev)).float()  # [i, k]
        changed = (changed | ((changed | removed).float() @ reach.T > 0)) & keep
        changes.append(changed)
    v, i = changed.nonzero(as_tuple=True)
    if dense is None:
        dense = V * N - len(v) <= DENSE_MAX_IDLE_PAIRS
    if dense:
        rows_out = model.encode_inputs(inputs, keep[None])[0][v, i]
    else:
        rows_out = _sparse_encoder(model, inputs, changes, keep, merge)
    mu_rows, _ = model.decode(rows_out[None, None], pad[0, i][None])
    mu_rows = mu_rows[0, 0]
    mu = torch.zeros(N, PRED, 2, dtype=x0.dtype, device=dev)
    mu[i[v == 0]] = mu_rows[v == 0]
    effects = torch.zeros(N, N, dtype=x0.dtype, device=dev)
    cf = v > 0
    effects[i[cf], v[cf] - 1] = (mu_rows[cf] - mu[i[cf]]).norm(dim=-1).mean(-1)
    if model.cfg.velocity_residual:
        mu = mu + model.constant_velocity(hist, valid, rot)[0]
    mu_world = frames.to_world(mu, origin[0], rot[0])
    return mu_world, effects


def _sparse_encoder(model: Forecaster, inputs, changes, keep, merge):
    """The encoder's output rows of the changed (variant, agent) pairs, in ``changes[-1].nonzero()``
    order, each layer computing only the pairs that ``changes`` marks for it, with keys from the factual
    scene except where those changed too.

    ``merge`` forces (True) or forbids (False) one social-attention call for the factual scene and
    the removals together; by default it is chosen per layer (see below)."""
    x0, pad, geo, links, _, _, _ = inputs
    _, N, T, d = x0.shape
    V, dev = len(keep), x0.device
    every = torch.arange(N, device=dev)
    rows_out = None
    socials = cast(Iterable[SocialAttention], model.social)   # to mypy a ModuleList holds plain Modules
    for layer, (temporal, social) in enumerate(zip(model.temporal, socials)):
        if layer == 0:
            # The first temporal layer sees one agent at a time: the same in every variant.
            base = temporal(x0[0], src_key_padding_mask=pad[0])                     # (N, T, d)
            kv = social.keys_values(base[None, None])
            state = None
        else:
            v, i = changes[layer - 1].nonzero(as_tuple=True)
            state = temporal(rows_out, src_key_padding_mask=pad[0, i])              # (R, T, d)
            base = torch.zeros(N, T, d, dtype=state.dtype, device=dev)
            base[i[v == 0]] = state[v == 0]                                         # the factual states
            kv = [t.expand(V, *t.shape[1:]).clone() for t in social.keys_values(base[None])]
            for t, rows in zip(kv, social.keys_values(state)):
                t[v, i] = rows
            kv = [t[None] for t in kv]
            where = torch.full((V, N), -1, dtype=torch.long, device=dev)
            where[v, i] = torch.arange(len(v), device=dev)
        changed = changes[layer]
        # Queries: each variant's changed agents, padded to the widest. The factual scene (all N agents)
        # goes in a call of its own unless the removals are nearly as wide: one call fewer is worth
        # up to a quarter of padding rows (small crowds, where the fixed cost per call dominates).
        widest = int(changed[1:].sum(1).max()) if V > 1 else 0
        merged = V * N <= 1.25 * (N + (V - 1) * widest) if merge is None else merge
        outs = []
        for part in [slice(0, V)] if merged else [slice(0, 1), slice(1, V)]:
            c = changed[part]
            count = c.sum(1)
            width = max(int(count.max()), 1)
            rows = torch.sort((~c).to(torch.uint8), dim=1, stable=True).indices[:, :width]      # (V', M)
            real = torch.arange(width, device=dev)[None] < count[:, None]
            query = base[rows]                                                        # (V', M, T, d)
            if state is not None:
                at = where[part][torch.arange(len(c), device=dev)[:, None], rows]
                query = torch.where((at >= 0)[..., None, None], state[at.clamp(min=0)], query)
            allowed = (links[layer][0][rows] & keep[part][:, None, None]) | (rows[:, :, None, None] == every)
            part_kv = [t if t.shape[1] == 1 else t[:, part] for t in kv]
            outs.append(social(query[None], part_kv, geo[layer][0], allowed[None], select=real[None], rows=rows))
        rows_out = torch.cat(outs)
    return rows_out
