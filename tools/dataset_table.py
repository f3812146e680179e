"""docs/dataset_stats.md: per-scene category statistics of our datasets beside the paper's table.

    .venv/bin/python tools/dataset_table.py data/open_area_train data/open_area_test \
        data/density_test data/narrow_street_test
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

# The paper's dataset table (appendix), per scene: non-causal, direct causal, indirect causal, total agents.
PAPER = {
    "open_area": (1.31, 8.35, 0.48, 13.03),
    "narrow_street": (6.13, 9.92, 1.47, 21.39),
    "density": (9.47, 12.27, 2.55, 29.98),
}
PAPER_NAME = {"open_area": "ID (open area)", "narrow_street": "OOD context (narrow street)",
              "density": "OOD density"}


def row(name, scenes, nc, dc, ic, total, amb=None):
    amb = total - 1 - nc - dc - ic if amb is None else amb
    return f"| {name} | {scenes} | {nc:.2f} | {dc:.2f} | {ic:.2f} | {amb:.2f} | {total:.2f} |"


def main(folders):
    lines = ["# Dataset statistics: ours beside the paper's", "",
             "Means per scene over the ego's neighbours (ego excluded from the four categories; total "
             "agents includes the ego). The paper gives no ambiguous column: there it is total - 1 - the "
             "other three. Made by `tools/dataset_table.py` from each dataset's `stats.json`.", "",
             "| set | scenes | non-causal | direct causal | indirect causal | ambiguous | total agents |",
             "|---|---|---|---|---|---|---|"]
    for folder in map(Path, folders):
        s = json.loads((folder / "stats.json").read_text())
        m = json.loads((folder / "manifest.json").read_text())
        sc = s["scenario"]
        lines.append(row(f"paper: {PAPER_NAME[sc]}", "", *PAPER[sc]).replace("|  |", "| |"))
        lines.append(row(f"**ours**: `{folder.name}` (seed {m['seed']}, removal {m['removal']})", s["scenes"],
                         s["non_causal_per_scene"], s["direct_causal_per_scene"], s["indirect_causal_per_scene"],
                         s["agents_per_scene"], s["ambiguous_per_scene"]))
    lines += ["", "Acceptance rates of the filters (smooth ego, ego deviating from its past's line by 0.5 m): " +
              ", ".join(f"`{Path(f).name}` {json.loads((Path(f) / 'stats.json').read_text())['acceptance_rate']:.2f}"
                        for f in folders), ""]
    out = Path(__file__).resolve().parents[1] / "docs" / "dataset_stats.md"
    out.write_text("\n".join(lines))
    print(out.read_text())


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", help="dataset folders with a stats.json each")
    main(ap.parse_args().folders)
