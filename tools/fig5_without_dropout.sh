#!/usr/bin/env bash
# Fig. 5 again, with the regularisers' comparisons free of dropout noise (docs/results.md, "Fig. 5 without
# dropout noise"): the control, augment, contrastive and ranking (the last two with
# compare_without_dropout) fine-tuned from the shipped one-decoder-layer baseline
# (models/synthetic_baseline.pt) at the CPU recipe, three seeds, two lanes of one core each; the
# baseline itself as a run of its own; then evaluated on the same 500 scenes of each test set by
# tools/results.py (the others-only diagnostic included) and drawn by tools/plot_fig5.py. Every step
# resumes. About 45 min on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
CP=.venv/bin/causal-predict
DATA=${DATA:-data}
RUNS=${RUNS:-runs}
SEEDS=${SEEDS:-0 1 2}
export NUMBA_NUM_THREADS=1

gen() { $CP sim generate --scenario "$1" --scenes "$2" --seed "$3" --out "$DATA/$4" --workers 2 --quiet; }
gen open_area 2000 0 open_area_train        # the recipe reads the first 2,000 scenes of the 20k set: these
gen open_area 1000 10 open_area_val
gen open_area 2000 1 open_area_test
gen density 2000 2 density_test
gen narrow_street 2000 3 narrow_street_test

MODEL='{"social_radius": [5.0, 2.0], "decoder_layers": 1}'
train() {   # config run-name seed [extra --set ...]
  local config=$1 name=$2 seed=$3
  shift 3
  $CP train --config "configs/$config.yaml" --out "$RUNS/nd_${name}_s$seed" --set seed="$seed" \
    --set init=models/synthetic_baseline.pt --set "model=$MODEL" --set threads=1 \
    --set train_data="$DATA/open_area_train" --set val_data="$DATA/open_area_val" "$@" --resume --quiet
}
for seed in $SEEDS; do
  (train ranking ranking "$seed" --set compare_without_dropout=true; train augment augment "$seed") &
  (train contrastive contrastive "$seed" --set compare_without_dropout=true
   train baseline_finetune control "$seed") &
  wait
done

# The baseline they start from, as a run folder tools/results.py can read.
mkdir -p "$RUNS/nd_baseline"
cp models/synthetic_baseline.pt "$RUNS/nd_baseline/best.pt"
.venv/bin/python - "$RUNS/nd_baseline" "$DATA/open_area_train" <<'PY'
import json, sys
from causal_predict_ros import Predictor
config = dict(Predictor.load(sys.argv[1] + "/best.pt").metadata["config"], train_data=sys.argv[2], init=None)
open(sys.argv[1] + "/config.json", "w").write(json.dumps(config))
PY

runs="$RUNS/nd_baseline"
for method in control augment contrastive ranking; do
  for seed in $SEEDS; do runs="$runs $RUNS/nd_${method}_s$seed"; done
done
.venv/bin/python tools/results.py --runs $runs --data-root "$DATA" --tests open_area density narrow_street \
  --table docs/results_table_no_dropout.md --plot docs/results/ace_by_quantile_no_dropout.png
.venv/bin/python tools/plot_fig5.py --seeds $SEEDS --out docs/results/ace_by_quantile_no_dropout.png \
  control=nd_control augment=nd_augment contrastive=nd_contrastive ranking=nd_ranking baseline=nd_baseline \
  --title "ACE by quantile of the true effect (ID test, start labels; regularisers without dropout noise)"
