# ETH-UCY, one fold: `causal-predict ethucy experiments` sets method, seed and the data folders per run
# (train_data: the fold's training windows at a fraction; val_data: its val/, which alone picks best.pt).
method: baseline
train_data: data/ethucy/zara1/train
val_data: data/ethucy/zara1/val
epochs: 3                    # the CPU recipe (docs/ethucy.md): 3 epochs with a cosine learning rate
batch_size: 16
lr: 7.5e-4
lr_schedule: cosine
lr_final_ratio: 0.05
one_scene_per_window: true   # every agent of a window is a target: one pass per window
size_buckets: true           # batches of similar crowd sizes, padding trimmed (2 to 80 people a window)
max_scene_agents: 24         # a bigger crowd is trained on as scenes of an agent and its 23 nearest
select_on: ade
# Sim-to-real (every method but baseline): each step also draws sim_batch_size simulated scenes, which
# carry only the method's part of the loss (the regulariser for contrastive and ranking)
sim_batch_size: 4
cf_per_scene: 4
regulariser_weight: 1000
margin: 0.001
compare_without_dropout: true   # the regulariser compares passes without dropout noise
seed: 0
threads: 1
model:
  social_radius: [5.0, 2.0]
