# AutoBots-style forecaster trained on simulated open-area scenes with the prediction loss only.
method: baseline
train_data: data/open_area_train
val_data: data/open_area_val
epochs: 6
batch_size: 32
lr: 7.5e-4
seed: 0
threads: 2
