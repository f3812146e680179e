# Fine-tune the baseline with the causal ranking regulariser (margin 0.001).
method: ranking
train_data: data/open_area_train
val_data: data/open_area_val
init: runs/baseline/best.pt
epochs: 3
batch_size: 16
lr: 2.34e-5
regulariser_weight: 1000
margin: 0.001
cf_per_scene: 8
seed: 0
threads: 1
