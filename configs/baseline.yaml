# AutoBots-style forecaster trained on simulated open-area scenes with the prediction loss only.
method: baseline
train_data: data/open_area_train
val_data: data/open_area_val
epochs: 6
batch_size: 32
lr: 7.5e-4
seed: 0
threads: 2
late_start_prob: 0.3      # a third of the neighbours are tracks that began late (live trackers do that)
# Social attention links agents within 5 m (the simulator's neighbour range) in the first encoder layer and
# 2 m in the second, which keeps a removal's influence local (see causal_predict_ros/model/autobots.py).
model:
  social_radius: [5.0, 2.0]
