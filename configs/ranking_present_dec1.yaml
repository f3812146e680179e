# Ranking fine-tuning on counterfactuals removed at the last observed frame (removal "present").
# On the one-decoder-layer baseline (configs/baseline_dec1.yaml).
method: ranking
train_data: data/open_area_train_present
val_data: data/open_area_val_present
init: runs/baseline_dec1/best.pt
epochs: 2
max_train_scenes: 2000   # CPU recipe: a 2k-scene slice of the 20k training set per fine-tuning run
batch_size: 16
lr: 2.34e-5
regulariser_weight: 1000
margin: 0.001
cf_per_scene: 4          # counterfactuals per scene (always one non-causal and one causal where present)
seed: 0
threads: 1
late_start_prob: 0.3      # a third of the neighbours are tracks that began late (live trackers do that)
# Social attention links agents within 5 m (the simulator's neighbour range) in the first encoder layer and
# 2 m in the second, which keeps a removal's influence local (see causal_predict_ros/model/autobots.py).
model:
  social_radius: [5.0, 2.0]
  decoder_layers: 1
