# A learned effect head (model/effect_head.py) trained with the forecaster: the prediction loss plus the
# head's loss against every labelled pair's present-removal effect (losses.effect_head_loss). Starts from
# the shipped default model (one decoder layer, ranking-fine-tuned on present removals); the head starts
# untrained. Model selection on the validation set's ACE, which for this model is the head's.
method: baseline
train_data: data/open_area_train_present
val_data: data/open_area_val_present
init: models/synthetic_ranking_present.pt
epochs: 4
batch_size: 16
lr: 2.0e-4
effect_head_weight: 200
effect_head_log_weight: 0.0
select_on: ace
seed: 0
threads: 1
late_start_prob: 0.3
model:
  social_radius: [5.0, 2.0]
  decoder_layers: 1
  effect_head: 128
