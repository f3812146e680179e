# A learned effect head (model/effect_head.py) trained with the forecaster: the prediction loss plus the
# head's loss against every labelled pair's present-removal effect (losses.effect_head_loss), the head
# reading two rollout guesses of the crowd model (sim/prior.py). Starts from models/synthetic_ranking_present.pt
# with a fresh head. models/synthetic_effect_head.pt is this for 3 epochs (run F of
# docs/notebook/2026-12-15-effect-head.md), then one more epoch at lr 5e-5 from F's last.pt (run G),
# then one more at lr 5e-5 from G with effect_head_indirect_weight 4 (run H,
# docs/notebook/2026-12-20-category-weights.md), then from H grown to read a third rollout guess
# (model effect_prior 3, effect_prior_steps 5) one more such epoch (run I,
# docs/notebook/2026-12-21-prior-ensemble.md), then the weight average of three more such epochs from I
# with effect_head_lr_scale 10, seeds 2, 3, 4 (K, docs/notebook/2026-12-21-head-seeds.md), then K grown
# to read a fourth prior channel (effect_prior 4: who looks direct), one such epoch at two seeds averaged (L,
# docs/notebook/2026-12-21-direct-flag.md), then L averaged with the same two epochs run with
# effect_head_direct_weight 1.3 (N, docs/notebook/2026-12-21-head-trade.md), then the weight average of
# one more epoch of the head alone (lr 5e-8, effect_head_lr_scale 10000) from L and from N at direct
# weight 1.15 (QR, the same notebook), then QR given the prior's learned heading rule
# (tools/fit_heading_net.py, model effect_prior_heading learned) and that last epoch again at direct weight 1
# and 1.15, averaged (V, docs/notebook/2026-12-21-goal-headings.md; the commands in models/synthetic_effect_head.md).
# Run with NUMBA_NUM_THREADS=1 beside another training: the prior's rollout is compiled numba code.
method: baseline
train_data: data/open_area_train_present
val_data: data/open_area_val_present
init: models/synthetic_ranking_present.pt
epochs: 3
batch_size: 16
lr: 2.0e-4
effect_head_weight: 400
effect_head_log_weight: 0.1
select_on: ace
seed: 0
threads: 1
late_start_prob: 0.3
model:
  social_radius: [5.0, 2.0]
  decoder_layers: 1
  effect_head: 128
  effect_prior: 2
