#!/usr/bin/env bash
# Probe: issue 14's scorecard of the default model on fresh pairs of present-removal test sets, one pair per
# seed S (open area: 400 scenes, seed S; density: 150 scenes, seed S+1), the sets deleted once scored.
#
#     [MODEL=synthetic_effect_head] [TAG=QR] bash docs/notebook/probes/fresh_pairs.sh OUT_DIR SEED [SEED ...]
#
# MODEL may name several models, space-separated: one record scores them all on the same sets (a key each,
# the model's name as given; scorecard_diff.py RECORD:KEY picks one).
# Writes OUT_DIR/s{S}_{S+1}_TAG.json (tools/effect_targets.py's record of MODEL, which names the sets it
# read: /tmp/fresh/S/open and /tmp/fresh/S/dens) and skips seeds already there; tabulate with
# scorecard_table.py. The same seeds give the same sets, so two models' records pair up.
set -euo pipefail
cd "$(dirname "$0")/../../.."
OUTD=$1; shift; mkdir -p "$OUTD"
read -r -a MODELS <<< "${MODEL:-synthetic_effect_head}"; TAG=${TAG:-QR}
for S in "$@"; do
  D=$((S + 1)); W=/tmp/fresh/$S; mkdir -p "$W"
  if [ ! -f "$OUTD/s${S}_${D}_${TAG}.json" ]; then
    .venv/bin/python -m causal_predict_ros sim generate --scenario open_area --scenes 400 --seed "$S" \
      --removal present --out "$W/open" --workers 1 --quiet
    .venv/bin/python -m causal_predict_ros sim generate --scenario density --scenes 150 --seed "$D" \
      --removal present --out "$W/dens" --workers 1 --quiet
    .venv/bin/python tools/effect_targets.py --models "${MODELS[@]}" --open-area "$W/open" \
      --density "$W/dens" --threads 1 --out "$W/r.json" > /dev/null
    cp "$W/r.json" "$OUTD/s${S}_${D}_${TAG}.json"
    echo "$S done $(date +%T)"
  fi
  rm -rf "$W/open" "$W/dens"
done
