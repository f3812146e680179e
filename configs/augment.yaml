# Fine-tune the baseline, also training on counterfactual scenes without a non-causal neighbour.
method: augment
train_data: data/open_area_train
val_data: data/open_area_val
init: runs/baseline/best.pt
epochs: 3
batch_size: 16
lr: 2.34e-5
seed: 0
threads: 1
