# A lighter forecaster: one decoder layer instead of two (bench/bench_row_cost.py: the decoder's work per
# decoded row bounds the removal pass's speed-up). Adapted from the two-layer baseline with its second
# decoder layer dropped (tools/drop_decoder_layers.py), then trained on the whole training set.
method: baseline
train_data: data/open_area_train
val_data: data/open_area_val
init: runs/baseline_dec1_init.pt
epochs: 3
batch_size: 32
lr: 3.0e-4
seed: 0
threads: 1
keep_epochs: true
late_start_prob: 0.3      # a third of the neighbours are tracks that began late (live trackers do that)
model:
  social_radius: [5.0, 2.0]
  decoder_layers: 1
