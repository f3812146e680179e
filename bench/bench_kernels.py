"""Why model/fast_layers.py exists: torch's stock kernels against plain matmuls at this model's shapes.

Times, interleaved, (1) softmax over rows of 12 (decoder self-attention) and of 30 (social attention
at 30 agents), torch.softmax against exp-and-divide (fast_layers.softmax takes the latter below 16),
and (2) the decoder stack of a shipped model, ``nn.TransformerDecoderLayer`` one by one against
fast_layers.decode, for 70 and 520 rows (what a
removal pass decodes at 10 and 30 agents). Both give the same numbers to float rounding.

    .venv/bin/python bench/bench_kernels.py [--threads 2]
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from bench_labels import machine
from bench_predict import interleaved
from causal_predict_ros import Predictor
from causal_predict_ros.constants import PRED_FRAMES as PRED
from causal_predict_ros.model import fast_layers


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="models/synthetic_ranking_present.pt")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--out", type=Path, default=Path("docs/benchmarks/kernels.json"))
    args = ap.parse_args()
    model = Predictor.load(args.model, threads=args.threads).model
    torch.manual_seed(0)
    rows = []
    with torch.inference_mode():
        for shape in ((70, 4, 12, 12), (30, 24, 8, 4, 30)):
            s = torch.randn(shape)

            def manual(s=s):
                e = (s - s.amax(-1, keepdim=True)).exp()
                return e / e.sum(-1, keepdim=True)
            stock, divide = interleaved([lambda s=s: torch.softmax(s, -1), manual], args.repeats)
            rows.append({"op": "softmax", "shape": list(shape), "torch_us": float(np.median(stock) * 1000),
                         "exp_divide_us": float(np.median(divide) * 1000),
                         "max_difference": float((torch.softmax(s, -1) - manual()).abs().max()),
                         "fast_layers_uses": "torch" if shape[-1] >= fast_layers.SHORT_ROW else "exp-and-divide"})
            print(json.dumps(rows[-1]), flush=True)
        layers, d = list(model.decoder), model.cfg.d_model
        for r in (70, 520):
            mem, pad = torch.randn(r, 8, d), torch.rand(r, 8) < 0.2
            pad[:, -1] = False

            def stock(r=r, mem=mem, pad=pad):
                q = model.queries.expand(r, PRED, d)
                for layer in layers:
                    q = layer(q, mem, memory_key_padding_mask=pad)
                return q

            def fast(mem=mem, pad=pad):
                return fast_layers.decode(layers, model.queries, mem, pad)

            a, b = interleaved([stock, fast], max(args.repeats // 10, 5))
            rows.append({"op": "decoder", "rows": r, "torch_ms": float(np.median(a)), "fast_ms": float(np.median(b)),
                         "max_difference": float((stock() - fast()).abs().max())})
            print(json.dumps(rows[-1]), flush=True)
    result = {"model": args.model, "torch_threads": args.threads, "torch": torch.__version__,
              "cpu_capability": torch.backends.cpu.get_cpu_capability(), "machine": machine(), "results": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
