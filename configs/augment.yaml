# Fine-tune the baseline, also training on counterfactual scenes without a non-causal neighbour.
method: augment
train_data: data/open_area_train
val_data: data/open_area_val
init: runs/baseline/best.pt
epochs: 2
max_train_scenes: 3000   # CPU recipe: a 3k-scene slice of the 20k training set per fine-tuning run
batch_size: 16
lr: 2.34e-5
seed: 0
threads: 1
