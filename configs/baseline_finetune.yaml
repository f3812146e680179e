# Control for the causal methods: the same fine-tuning budget as augment/contrastive/ranking, with the
# prediction loss alone.
method: baseline
train_data: data/open_area_train
val_data: data/open_area_val
init: runs/baseline/best.pt
epochs: 2
max_train_scenes: 3000
batch_size: 16
lr: 2.34e-5
seed: 0
threads: 2
