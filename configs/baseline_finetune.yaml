# Control for the causal methods: the same fine-tuning budget as augment/contrastive/ranking, with the
# prediction loss alone.
method: baseline
train_data: data/open_area_train
val_data: data/open_area_val
init: runs/baseline/best.pt
epochs: 2
max_train_scenes: 2000
batch_size: 16
lr: 2.34e-5
seed: 0
threads: 2
late_start_prob: 0.3      # a third of the neighbours are tracks that began late (live trackers do that)
# Social attention links agents within 5 m (the simulator's neighbour range) in the first encoder layer and
# 2 m in the second, which keeps a removal's influence local (see causal_predict_ros/model/autobots.py).
model:
  social_radius: [5.0, 2.0]
