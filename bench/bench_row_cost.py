"""What one more decoded row costs: the decoder stack's time against its number of rows, run as it ships
(eager) and compiled by ``torch.compile`` (fused kernels), to see which part of a removal pass batching
can remove.

A removal pass decodes one row per changed (variant, agent) pair; the naive loop decodes about as many
rows in N + 1 small calls. Batching removes the fixed cost per call, not the cost per row, so the
speed-up over the loop is bounded by how the two compare. Fitting time = fixed + per_row x rows over
several row counts gives both, for both implementations; the matrix products alone set a floor on
per_row (``gemm_flops_per_row``, divided by the rate a large matrix product reaches on this host).

    .venv/bin/python bench/bench_row_cost.py [--threads 2]   # about 2 minutes, 40 s of it compiling
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from bench_labels import machine
from bench_predict import interleaved
from causal_predict_ros import Predictor
from causal_predict_ros.constants import OBS_FRAMES as OBS
from causal_predict_ros.constants import PRED_FRAMES as PRED
from causal_predict_ros.model import fast_layers

ROWS = (10, 30, 60, 110, 200)


def gemm_flops_per_row(cfg) -> int:
    """Multiply-adds x 2 of the decoder's matrix products per row (12 queries over 8 encoded steps);
    the first layer's self-attention and query projection see only the shared learned queries."""
    d, ff = cfg.d_model, cfg.ff
    memory_kv = OBS * d * 2 * d
    per_layer = memory_kv + PRED * d * d + 2 * PRED * d * ff          # keys/values, output, feed-forward
    later = PRED * d * 3 * d + PRED * d * d + PRED * d * d            # self-attention in/out, cross query
    return 2 * (cfg.decoder_layers * per_layer + (cfg.decoder_layers - 1) * later)


def matmul_gflops() -> float:
    """The rate of one large matrix product, (4096 x 64) @ (64 x 192), the decoder's commonest shape."""
    a, b = torch.randn(4096, 64), torch.randn(64, 192)
    times = interleaved([lambda: a @ b], 200)[0]
    return 2 * 4096 * 64 * 192 / (float(np.median(times)) / 1000) / 1e9


def fit(rows, ms):
    per_row, fixed = np.polyfit(np.asarray(rows, float), np.asarray(ms, float), 1)
    return float(fixed), float(per_row * 1000)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="models/synthetic_ranking_present.pt")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=100)
    ap.add_argument("--out", type=Path, default=Path("docs/benchmarks/row_cost.json"))
    args = ap.parse_args()
    model = Predictor.load(args.model, threads=args.threads).model
    layers, d = list(model.decoder), model.cfg.d_model

    def decoder(mem, pad):
        return model.head(fast_layers.decode(layers, model.queries, mem, pad))

    torch.manual_seed(0)
    with torch.inference_mode():
        started = time.perf_counter()
        compiled = torch.compile(decoder, dynamic=True)
        compiled(torch.randn(ROWS[0], OBS, d), torch.zeros(ROWS[0], OBS, dtype=torch.bool))
        compile_s = time.perf_counter() - started
        measured = []
        for r in ROWS:
            mem, pad = torch.randn(r, OBS, d), torch.rand(r, OBS) < 0.2
            pad[:, -1] = False
            eager_ms, compiled_ms = (float(np.median(t)) for t in
                                     interleaved([lambda mem=mem, pad=pad: decoder(mem, pad),
                                                  lambda mem=mem, pad=pad: compiled(mem, pad)],
                                                 args.repeats))
            measured.append({"rows": r, "eager_ms": round(eager_ms, 3), "compiled_ms": round(compiled_ms, 3),
                             "max_difference": float((decoder(mem, pad) - compiled(mem, pad)).abs().max())})
            print(json.dumps(measured[-1]), flush=True)
        rate = matmul_gflops()
    flops = gemm_flops_per_row(model.cfg)
    summary = {}
    for kind in ("eager", "compiled"):
        fixed, per_row = fit(ROWS, [m[f"{kind}_ms"] for m in measured])
        summary[kind] = {"fixed_ms": round(fixed, 3), "per_row_us": round(per_row, 2)}
    result = {"model": args.model, "torch_threads": args.threads, "torch": torch.__version__,
              "machine": machine(), "compile_s": round(compile_s, 1), "results": measured, "fit": summary,
              "gemm_flops_per_row": flops, "matmul_gflops": round(rate, 1),
              "gemm_floor_per_row_us": round(flops / (rate * 1e9) * 1e6, 2)}
    print(json.dumps({k: result[k] for k in ("fit", "matmul_gflops", "gemm_floor_per_row_us")}))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
