#!/usr/bin/env bash
# The synthetic experiments of docs/results.md, end to end, on a 2-core machine. Every step resumes:
# datasets skip finished shards, training resumes from last.pt, evaluations reuse their JSON.
set -euo pipefail
cd "$(dirname "$0")/../.."
CP=.venv/bin/causal-predict
SEEDS=${SEEDS:-0}

gen() { $CP sim generate --scenario "$1" --scenes "$2" --seed "$3" --out "$4" ${5:+--removal $5} --workers 2 --quiet; }
gen open_area 20000 0 data/open_area_train
gen open_area 1000 10 data/open_area_val
gen open_area 2000 1 data/open_area_test
gen density 2000 2 data/density_test
gen narrow_street 2000 3 data/narrow_street_test
gen open_area 20000 0 data/open_area_train_present present
gen open_area 1000 10 data/open_area_val_present present
gen open_area 2000 1 data/open_area_test_present present

train() { $CP train --config "configs/$1.yaml" --out "runs/$2" --set seed="$3" --resume --quiet; }
train baseline baseline 0
for seed in $SEEDS; do
  # Two lanes, one core each.
  (train ranking "ranking_s$seed" "$seed"; train augment "augment_s$seed" "$seed";
   train baseline_finetune "baseline_ft_s$seed" "$seed") &
  (train contrastive "contrastive_s$seed" "$seed"; train ranking_present "ranking_present_s$seed" "$seed") &
  wait
done
runs="runs/baseline"
for seed in $SEEDS; do
  runs="$runs runs/baseline_ft_s$seed runs/augment_s$seed runs/contrastive_s$seed runs/ranking_s$seed"
  runs="$runs runs/ranking_present_s$seed"
done
.venv/bin/python tools/results.py --runs $runs

# The paper's fine-tuning budget (10 epochs over all 20k scenes), one seed of ranking beside the control,
# contrastive and augment: about 4 CPU hours per ranking or contrastive run at one thread, so it is opt-in
# (PAPER_BUDGET=1) and resumes where it stopped. Validation metrics per epoch land in runs/paper_*_s0/metrics.csv.
if [ "${PAPER_BUDGET:-0}" = 1 ]; then
  paper() { $CP train --config "configs/$1.yaml" --out "runs/$2" --set seed=0 --set epochs=10 \
              --set max_train_scenes=20000 --set threads=1 --set keep_epochs=true --resume --quiet; }
  paper ranking paper_ranking_s0 &
  (paper baseline_finetune paper_control_s0; paper contrastive paper_contrastive_s0;
   paper augment paper_augment_s0) &
  wait
  .venv/bin/python tools/results.py --runs runs/paper_{ranking,control,contrastive,augment}_s0 \
    --tests open_area density narrow_street --no-tables
fi

# The shipped models (one decoder layer, docs/results.md "The shipped models"): the two-layer baseline
# above with its second decoder layer dropped, 3 more epochs, then the ranking fine-tunes; evaluated
# and copied into models/ with their cards (SHIPPED=1).
if [ "${SHIPPED:-0}" = 1 ]; then
  [ -f runs/baseline_dec1_init.pt ] ||
    .venv/bin/python tools/drop_decoder_layers.py runs/baseline/best.pt --keep 1 --out runs/baseline_dec1_init.pt
  $CP train --config configs/baseline_dec1.yaml --out runs/baseline_dec1 --resume --quiet
  train ranking_dec1 ranking_dec1_s0 0 & train ranking_present_dec1 ranking_present_dec1_s0 0 & wait
  .venv/bin/python tools/results.py --runs runs/baseline_dec1 runs/ranking_dec1_s0 runs/ranking_present_dec1_s0 --no-tables
  for pair in "baseline_dec1 synthetic_baseline" "ranking_dec1_s0 synthetic_ranking" \
              "ranking_present_dec1_s0 synthetic_ranking_present"; do
    set -- $pair
    .venv/bin/python tools/ship_model.py "runs/$1" "models/$2" > /dev/null
  done
fi
