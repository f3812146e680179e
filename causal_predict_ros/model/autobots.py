"""An AutoBots-family forecaster that predicts every agent of a scene in one pass.

Encoder (AutoBots): per layer, temporal attention along each agent's own 8 observed steps, then social
attention across agents at each time step. Decoder (AutoBots): 12 learned queries per agent attend to
each other and to that agent's encoded history; one Laplace distribution per future step.

Two choices make counterfactual queries exact and cheap:
- every agent is encoded in its own frame (frames.py) and social attention sees other agents only
  through pairwise relative geometry (a per-head attention bias plus geometric values), so nothing
  depends on a scene-wide statistic;
- a counterfactual "agent j removed" is a key mask in social attention. Variants share the first
  temporal layer and the pairwise geometry, and masking j gives the same forecasts as deleting j's
  history from the input (test/test_model.py checks it to 1e-4 m). With a ``social_radius``, removing
  j only changes the agents a chain of links reaches: removal.py computes just those.
"""
from __future__ import annotations

from collections.abc import Iterable
from dataclasses import asdict, dataclass, fields
from typing import cast

import torch
from torch import nn

from ..constants import FRAME_DT, HEADING_RULES, PRIOR_CHANNELS
from ..constants import OBS_FRAMES as OBS
from ..constants import PRED_FRAMES as PRED
from ..errors import ConfigError
from . import fast_layers, frames
from .effect_head import EffectHead
from .heading_net import HeadingNet


@dataclass(frozen=True)
class ModelConfig:
    d_model: int = 64
    heads: int = 4
    ff: int = 192
    encoder_layers: int = 2
    decoder_layers: int = 2
    dropout: float = 0.1
    geometry_dim: int = 8          # geometric value features per head in social attention
    projection: tuple = (256, 128)  # regulariser head after the flattened ego encoding
    # Per encoder layer, the distance (m) within which social attention links two agents at a step;
    # None links every pair. A radius keeps a removal's influence local, which removal_effects exploits.
    social_radius: tuple | None = None
    # Width of the learned effect estimator (effect_head.py) that forward(with_effects=True) runs; 0: none
    # (the model's effects then come from removing each agent, removal.py).
    effect_head: int = 0
    # The effect head also reads this many of the crowd model's rollout guesses (sim/prior.py); 0: none.
    effect_prior: int = 0
    # ORCA steps a 0.4 s frame of that rollout. The prior is most of an effect pass's cost; a head reads it
    # as well at coarser steps than it was trained with (docs/notebook/2026-12-20-effect-coverage.md).
    effect_prior_steps: int = 10
    # Which way the rollout's agents are taken to head (sim/headings.py): along the observed displacement,
    # along the last frame walked straight at full speed, or by a learned network the model then carries
    # (heading_net; docs/notebook/2026-12-21-goal-headings.md).
    effect_prior_heading: str = "displacement"
    # Forecast offsets from constant velocity (the last observed step carried on) instead of from the
    # last position: on real pedestrians constant velocity is a strong forecast by itself.
    velocity_residual: bool = False

    def __post_init__(self):
        if isinstance(self.effect_head, bool) or not isinstance(self.effect_head, int) or self.effect_head < 0:
            raise ConfigError(f"effect_head must be a width of at least 0 (0: none), not {self.effect_head!r}")
        if self.effect_prior not in range(PRIOR_CHANNELS + 1) or (self.effect_prior and not self.effect_head):
            raise ConfigError(f"effect_prior must be 0 to {PRIOR_CHANNELS} prior channels, and needs an effect "
                              f"head; got {self.effect_prior!r} with effect_head {self.effect_head!r}")
        if isinstance(self.effect_prior_steps, bool) or not isinstance(self.effect_prior_steps, int) \
                or not 1 <= self.effect_prior_steps <= 40:
            raise ConfigError(f"effect_prior_steps must be 1 to 40 ORCA steps a frame, not {self.effect_prior_steps!r}")
        if self.effect_prior_steps != ModelConfig.effect_prior_steps and not self.effect_prior:
            raise ConfigError(f"effect_prior_steps {self.effect_prior_steps} needs a rollout prior "
                              f"(effect_prior 1 to {PRIOR_CHANNELS})")
        if self.effect_prior_heading not in HEADING_RULES:
            raise ConfigError(f"effect_prior_heading must be one of {', '.join(HEADING_RULES)}, "
                              f"not {self.effect_prior_heading!r}")
        if self.effect_prior_heading != ModelConfig.effect_prior_heading and not self.effect_prior:
            raise ConfigError(f"effect_prior_heading {self.effect_prior_heading!r} needs a rollout prior "
                              f"(effect_prior 1 to {PRIOR_CHANNELS})")
        if not isinstance(self.velocity_residual, bool):
            raise ConfigError(f"velocity_residual must be true or false, not {self.velocity_residual!r}")
        if self.social_radius is not None and len(self.social_radius) != self.encoder_layers:
            raise ConfigError(f"social_radius needs one radius per encoder layer ({self.encoder_layers}), "
                              f"got {list(self.social_radius)}")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["projection"] = list(self.projection)
        if self.social_radius is not None:
            d["social_radius"] = [float(r) for r in self.social_radius]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> ModelConfig:
        """The config a file or a training config gives; ConfigError for unknown keys or bad values."""
        try:
            d = dict(d)
            if "projection" in d:
                d["projection"] = tuple(d["projection"])
            if d.get("social_radius") is not None:
                d["social_radius"] = tuple(float(r) for r in d["social_radius"])
        except (TypeError, ValueError) as e:     # how dict(), tuple() and float() reject a value
            raise ConfigError(f"bad model config ({e})") from None
        unknown = sorted(set(d) - {f.name for f in fields(cls)})
        if unknown:
            raise ConfigError(f"unknown model setting(s) {', '.join(unknown)}")
        return cls(**d)


def pair_features(hist, valid, origin, rot):
    """(B, T, N, N, 7): j relative to i at each step, in i's frame: offset, distance, relative velocity,
    and the rotation between the two frames (cos, sin)."""
    vel = torch.zeros_like(hist)
    vel[..., 1:, :] = (hist[..., 1:, :] - hist[..., :-1, :]) / FRAME_DT
    vel = vel * (valid[..., :, None] & torch.cat([valid[..., :1], valid[..., :-1]], -1)[..., None])
    pos = hist.transpose(1, 2)                                   # (B, T, N, 2)
    v = vel.transpose(1, 2)
    offset = pos[:, :, None, :, :] - pos[:, :, :, None, :]       # [b, t, i, j] = p_j - p_i
    dvel = v[:, :, None, :, :] - v[:, :, :, None, :]
    offset = torch.einsum("bixy,btijy->btijx", rot, offset)     # into i's frame
    dvel = torch.einsum("bixy,btijy->btijx", rot, dvel)
    # Relative rotation between frames: i's forward axis against j's.
    fwd = rot[..., 1, :]                                         # (B, N, 2) forward axis in world
    cos = torch.einsum("bix,bjx->bij", fwd, fwd)
    sin = fwd[:, :, None, 0] * fwd[:, None, :, 1] - fwd[:, :, None, 1] * fwd[:, None, :, 0]
    T = hist.shape[2]
    rel_rot = torch.stack([cos, sin], -1)[:, None].expand(-1, T, -1, -1, -1)
    feats = torch.cat([offset, offset.norm(dim=-1, keepdim=True), dvel, rel_rot], -1)
    return torch.nan_to_num(feats, nan=0.0, posinf=0.0, neginf=0.0)


class SocialAttention(nn.Module):
    """Attention across agents at each time step, with relative geometry as bias and values.

    Queries may be a subset of the agents (the rows that a counterfactual changes); keys are all agents.
    """

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        d, h, g = cfg.d_model, cfg.heads, cfg.geometry_dim
        self.d, self.h, self.dh, self.g = d, h, d // h, g
        self.norm = nn.LayerNorm(d)
        self.qkv = nn.Linear(d, 3 * d)
        self.geometry = nn.Sequential(nn.Linear(7, 32), nn.GELU(), nn.Linear(32, h * (1 + g)))
        self.out = nn.Linear(d + h * g, d)
        self.drop = nn.Dropout(cfg.dropout)
        self.ff = nn.Sequential(nn.LayerNorm(d), nn.Linear(d, cfg.ff), nn.GELU(), nn.Dropout(cfg.dropout),
                                nn.Linear(cfg.ff, d), nn.Dropout(cfg.dropout))

    def geometry_terms(self, pairs):
        """(B, N, T, N, h, 1 + g): per-head bias and geometric values of each [query, step, key]."""
        return self.geometry(pairs).unflatten(-1, (self.h, 1 + self.g))

    def keys_values(self, x):
        """Keys and values (..., N, T, h, dh) of agent states (..., N, T, d)."""
        d = self.d
        kv = nn.functional.linear(self.norm(x), self.qkv.weight[d:], self.qkv.bias[d:])
        return kv.unflatten(-1, (2, self.h, self.dh)).unbind(-3)

    def forward(self, xq, kv, geo, allowed, select=None, rows=None):
        """xq (B, V, M, T, d) query agents; kv: keys and values (B, V or 1, N, T, h, dh) of every agent;
        allowed (B, V, M, T, N) which keys each query row attends; geo (B, V or 1, M, T, N, h, 1 + g) the
        query rows' geometry terms. Returns the updated query rows, or with ``select`` (B, V, M) bool only
        the selected ones, flattened to (R, T, d).

        Sparse form (B = 1): ``rows`` (V, M) names each query row's agent and geo is the whole table
        (N, T, N, h, 1 + g); the geometric values are then applied agent by agent instead of being
        copied out for every row (they are the largest tensor here)."""
        d, h = self.d, self.h
        k, v = kv
        q = nn.functional.linear(self.norm(xq), self.qkv.weight[:d], self.qkv.bias[:d]).unflatten(-1, (h, -1))
        bias = geo[..., 0] if rows is None else geo[..., 0][rows][None]        # (B, V, M, T, N, h)
        scores = torch.einsum("bvmthd,bvjthd->bvmthj", q, k) / self.dh ** 0.5 + bias.transpose(-1, -2)
        scores = scores.masked_fill(~allowed[..., None, :], float("-inf"))
        attn = fast_layers.softmax(scores)
        out_v = torch.einsum("bvmthj,bvjthd->bvmthd", attn, v).flatten(-2)
        if rows is None:
            out_g = torch.einsum("bvmthj,bvmtjhg->bvmthg", attn, geo[..., 1:]).flatten(-2)
            out = torch.cat([out_v, out_g], -1)
            if select is not None:
                xq, out = xq[select], out[select]
        else:
            keep = select[0] if select is not None else torch.ones(rows.shape, dtype=torch.bool, device=rows.device)
            agent = rows[keep]                                                # (R,) query agent of each row
            attn = attn[0][keep]                                              # (R, T, h, N)
            order = torch.argsort(agent, stable=True)
            counts = torch.bincount(agent, minlength=geo.shape[0])
            slot = torch.arange(len(agent), device=agent.device) - (torch.cumsum(counts, 0) - counts)[agent[order]]
            by_agent = attn.new_zeros(geo.shape[0], int(counts.max()) if len(agent) else 0, *attn.shape[1:])
            by_agent[agent[order], slot] = attn[order]
            g = torch.einsum("isthj,itjhg->isthg", by_agent, geo[..., 1:])
            out_g = torch.empty(len(agent), *g.shape[2:], dtype=g.dtype, device=g.device)
            out_g[order] = g[agent[order], slot]
            xq = xq[0][keep]
            out = torch.cat([out_v[0][keep], out_g.flatten(-2)], -1)
        x = xq + self.drop(self.out(out))
        return x + self.ff(x)


class Forecaster(nn.Module):
    def __init__(self, cfg: ModelConfig = ModelConfig()):
        super().__init__()
        self.cfg = cfg
        d = cfg.d_model
        self.embed = nn.Linear(4, d)
        self.time = nn.Parameter(torch.randn(OBS, d) * 0.02)
        self.temporal = nn.ModuleList([
            nn.TransformerEncoderLayer(d, cfg.heads, cfg.ff, cfg.dropout, activation="gelu", batch_first=True,
                                       norm_first=True) for _ in range(cfg.encoder_layers)])
        self.social = nn.ModuleList([SocialAttention(cfg) for _ in range(cfg.encoder_layers)])
        self.queries = nn.Parameter(torch.randn(PRED, d) * 0.02)
        self.decoder = nn.ModuleList([
            nn.TransformerDecoderLayer(d, cfg.heads, cfg.ff, cfg.dropout, activation="gelu", batch_first=True,
                                       norm_first=True) for _ in range(cfg.decoder_layers)])
        self.head = nn.Sequential(nn.LayerNorm(d), nn.Linear(d, 4))
        p1, p2 = cfg.projection
        self.projection = nn.Sequential(nn.Linear(OBS * d, p1), nn.ReLU(), nn.Linear(p1, p2))
        self.effect_head = EffectHead(d, OBS, cfg.effect_head, cfg.effect_prior) if cfg.effect_head else None
        # The prior's learned heading rule (sim/headings.py); trained apart, read by the prior in numpy.
        self.heading_net = HeadingNet(OBS) if cfg.effect_prior_heading == "learned" else None

    def heading_weights(self) -> list | None:
        """The learned heading rule's weights for the prior (sim/prior.prior_effects), None without it."""
        return None if self.heading_net is None else self.heading_net.arrays()

    def prior_settings(self):
        """The rollout prior its effect head reads (sim/prior.PriorSettings), None for a model without one."""
        from ..sim.prior import PriorSettings  # the rollout (numba) loads only for a model that needs it
        cfg = self.cfg
        if not cfg.effect_prior:
            return None
        return PriorSettings(cfg.effect_prior, cfg.effect_prior_steps, cfg.effect_prior_heading,
                             self.heading_weights())

    def inputs(self, hist, valid):
        """Everything the layers need that no counterfactual changes: embedded histories (B, N, T, d),
        temporal padding (B, N, T), each social layer's geometry terms and which pairs it may connect
        ((B, T, N, N): key observed, within the layer's radius), the agents' frames, and the pairs' geometry
        (B, N, T, N, 7) [i, t, j] (pair_features; the effect head reads it too)."""
        B, N, T, _ = hist.shape
        assert T == OBS, f"expected {OBS} observed steps, got {T}"
        hist = torch.where(valid[..., None], hist, torch.zeros_like(hist))
        origin, rot = frames.agent_frames(hist, valid)
        local = frames.to_local(hist, origin, rot)
        step = torch.zeros_like(local)
        both = valid[..., 1:] & valid[..., :-1]
        step[..., 1:, :] = torch.where(both[..., None], local[..., 1:, :] - local[..., :-1, :], 0.0)
        local = torch.where(valid[..., None], local, torch.zeros_like(local))
        x = self.embed(torch.cat([local, step], -1)) + self.time
        # An agent with no observation at all still needs one key for its own (discarded) attention.
        pad = ~valid
        pad[..., -1] &= valid.any(-1)
        pairs = pair_features(hist, valid, origin, rot).transpose(1, 2).contiguous()   # (B, N, T, N, 7) [i, t, j]
        observed = valid[:, None].expand(B, N, N, T).transpose(2, 3)       # key j observed at t
        links = []
        for layer in range(self.cfg.encoder_layers):
            if self.cfg.social_radius is None:
                links.append(observed)
            else:
                near = (pairs[..., 2] <= self.cfg.social_radius[layer]) & valid[..., None]
                links.append(observed & near)
        geo = [social.geometry_terms(pairs) for social in self.social]
        return x, pad, geo, links, origin, rot, pairs

    def encode(self, hist, valid, keep=None, only: int | None = None):
        """Encoded histories (B, V, N, T, d) and the frames. hist (B, N, T, 2) world, NaN allowed where
        invalid; valid (B, N, T); keep (B, V, N) which agents each variant keeps (default: one variant
        with every agent that has an observation); ``only``: encode just that agent slot (N = 1 in the
        encoding; frames and padding stay whole)."""
        return self._encoded(self.inputs(hist, valid), valid, keep, only)

    def _encoded(self, inputs, valid, keep, only):
        _, pad, _, _, origin, rot, _ = inputs
        if keep is None:
            keep = valid.any(-1)[:, None]
        return self.encode_inputs(inputs, keep, only), origin, rot, pad

    def encode_inputs(self, inputs, keep, only: int | None = None):
        """``encode`` of precomputed ``inputs``: (B, V, N, T, d) for keep (B, V, N), or (B, V, 1, T, d)
        with ``only``."""
        x, pad, geo, links, _, _, _ = inputs
        B, N, T, _ = x.shape
        V = keep.shape[1]
        eye = torch.eye(N, dtype=torch.bool, device=x.device)[:, None, :]
        last = len(self.social) - 1
        # The first temporal layer sees one agent at a time, so it is the same in every variant, and so
        # are the first social layer's queries, keys and values: x keeps a variant axis of 1 until the
        # keep-masks of that layer's attention broadcast it to V.
        x = x[:, None]
        socials = cast(Iterable[SocialAttention], self.social)   # to mypy a ModuleList holds plain Modules
        for layer, (temporal, social) in enumerate(zip(self.temporal, socials)):
            W = x.shape[1]
            x = temporal(x.reshape(B * W * N, T, -1),
                         src_key_padding_mask=pad[:, None].expand(B, W, N, T).reshape(B * W * N, T))
            x = x.view(B, W, N, T, -1)
            allowed = (links[layer][:, None] & keep[:, :, None, None, :]) | eye
            query, query_geo = x, geo[layer][:, None]
            if only is not None and layer == last:
                # Every agent is a key of the last social layer, but only one needs to be its query.
                s = slice(only, only + 1)
                query, query_geo, allowed = x[:, :, s], query_geo[:, :, s], allowed[:, :, s]
            x = social(query, social.keys_values(x), query_geo, allowed)
        return x.expand(B, V, *x.shape[2:])

    def decode(self, memory, pad):
        """Laplace location and scale (B, V, N, 12, 2) in each agent's frame."""
        B, V, N, T, d = memory.shape
        mem = memory.reshape(B * V * N, T, d)
        mask = pad[:, None].expand(B, V, N, T).reshape(B * V * N, T)
        if self.training:
            q = self.queries.expand(B * V * N, PRED, d)
            for layer in self.decoder:
                q = layer(q, mem, memory_key_padding_mask=mask)
        else:
            q = fast_layers.decode(list(self.decoder), self.queries, mem, mask)
        out = self.head(q).view(B, V, N, PRED, 4)
        return out[..., :2], torch.nn.functional.softplus(out[..., 2:]) + 1e-3

    def forward(self, hist, valid, keep=None, only: int | None = None, with_effects: bool = False, prior=None):
        """Forecasts in the world frame: dict(mu, scale (B, V, N, 12, 2), memory, origin, rot, pairs (the
        pairs' geometry, for ``pair_effects`` of this encoding later)).

        ``only``: decode just that agent slot (N = 1 in the outputs), when only its forecast is needed.
        ``with_effects``: also the effect head's estimates, ``effects`` (B, N, N) [i, j] (one variant, every
        agent: no ``keep`` or ``only``), with ``prior`` (B, N, N) for a head that reads it (sim/prior.py).
        """
        inputs = self.inputs(hist, valid)
        memory, origin, rot, pad = self._encoded(inputs, valid, keep, only)
        effects = self.pair_effects(memory, inputs[-1], valid, prior) if with_effects else None
        decoded_hist, decoded_valid = hist, valid
        if only is not None:
            s = slice(only, only + 1)
            origin, rot, pad = origin[:, s], rot[:, s], pad[:, s]
            decoded_hist, decoded_valid = hist[:, s], valid[:, s]
        mu, scale = self.decode(memory, pad)
        if self.cfg.velocity_residual:
            mu = mu + self.constant_velocity(decoded_hist, decoded_valid, rot)[:, None]
        mu_world = frames.to_world(mu, origin[:, None], rot[:, None])
        return {"mu": mu_world, "mu_local": mu, "scale": scale, "memory": memory, "origin": origin, "rot": rot,
                "effects": effects, "pairs": inputs[-1]}

    @staticmethod
    def constant_velocity(hist, valid, rot):
        """(B, N, 12, 2) in each agent's frame: what ``velocity_residual`` adds to the decoder's offsets."""
        hist = torch.where(valid[..., None], hist, torch.zeros_like(hist))
        return frames.constant_velocity(hist, valid, rot, PRED)

    def pair_effects(self, memory, pairs, valid, prior=None):
        """The effect head's (B, N, N) estimates from the encoding of one variant with every agent and the
        pairs' geometry that ``inputs`` computed for it, (B, N, T, N, 7) [i, t, j]."""
        if self.effect_head is None:
            raise ConfigError("this model has no effect head (model config effect_head: 0)")
        if memory.shape[1] != 1 or memory.shape[2] != valid.shape[1]:
            raise ValueError("the effect head needs one variant with every agent encoded")
        return self.effect_head(memory[:, 0, :, -1], pairs, valid, prior)

    def embedding(self, memory: torch.Tensor) -> torch.Tensor:
        """The regulariser's L2-normalised projection of encoded histories (..., T, d) -> (..., p)."""
        z = self.projection(memory.flatten(-2))
        return torch.nn.functional.normalize(z, dim=-1)
