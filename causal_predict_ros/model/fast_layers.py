"""Inference-time forward of the decoder's ``nn.TransformerDecoderLayer``s, written with plain matmuls.

Same weights, same arithmetic up to float rounding (test/test_model.py), but faster on a CPU for this
model's shapes (``bench/bench_kernels.py``: the decoder stack in 23-25% less time at 70 and 520 rows): torch's
fused attention kernel has a high fixed cost for sequences of 8 to 12 steps, and its AVX-512 softmax
is about 2.5x slower than exp-and-divide on rows shorter than one vector register (16 floats), though
about 3x faster on rows of 30; ``softmax`` picks by row length (social attention over fewer than 16
agents uses it too).
Training keeps the stock modules (dropout, autograd); only eval-mode calls come here.
"""
from __future__ import annotations

import torch
from torch import nn

F = nn.functional


SHORT_ROW = 16     # floats in one AVX-512 register: below it torch's softmax kernel is the slow one


def softmax(scores: torch.Tensor) -> torch.Tensor:
    """Softmax over the last axis; every row needs one finite entry (masked entries are -inf)."""
    if scores.shape[-1] >= SHORT_ROW:
        return torch.softmax(scores, dim=-1)
    e = (scores - scores.amax(-1, keepdim=True)).exp()
    return e / e.sum(-1, keepdim=True)


def attention(mha: nn.MultiheadAttention, query: torch.Tensor, memory: torch.Tensor,
              ignore: torch.Tensor | None) -> torch.Tensor:
    """``mha`` (batch_first, no dropout) of query (R, L, d), or one query (L, d) shared by every row,
    over memory (R, S, d); ``ignore`` (R, S) True where a key is padding. Returns (R, L, d)."""
    d, h = mha.embed_dim, mha.num_heads
    w, b = mha.in_proj_weight, mha.in_proj_bias
    q = F.linear(query, w[:d], b[:d]).unflatten(-1, (h, -1))
    k, v = F.linear(memory, w[d:], b[d:]).unflatten(-1, (2, h, -1)).unbind(-3)
    shared = "lhc" if query.dim() == 2 else "rlhc"
    scores = torch.einsum(f"{shared},rshc->rhls", q, k) * q.shape[-1] ** -0.5
    if ignore is not None:
        scores = scores.masked_fill(ignore[:, None, None, :], float("-inf"))
    out = torch.einsum("rhls,rshc->rlhc", softmax(scores), v).flatten(-2)
    return F.linear(out, mha.out_proj.weight, mha.out_proj.bias)


def feed_forward(layer: nn.TransformerDecoderLayer, x: torch.Tensor) -> torch.Tensor:
    return layer.linear2(F.gelu(layer.linear1(x)))


def decode(layers, queries: torch.Tensor, memory: torch.Tensor, ignore: torch.Tensor) -> torch.Tensor:
    """The decoder stack (norm_first layers) of learned queries (L, d) over memory (R, S, d).

    The first layer's self-attention and its cross-attention query see only the learned queries, the
    same for every row, so they run once."""
    first = layers[0]
    q0 = queries + attention(first.self_attn, first.norm1(queries), first.norm1(queries)[None], None)[0]
    q = q0 + attention(first.multihead_attn, first.norm2(q0), memory, ignore)
    q = q + feed_forward(first, first.norm3(q))
    for layer in layers[1:]:
        y = layer.norm1(q)
        q = q + attention(layer.self_attn, y, y, None)
        q = q + attention(layer.multihead_attn, layer.norm2(q), memory, ignore)
        q = q + feed_forward(layer, layer.norm3(q))
    return q
