"""The numbers every part of the project shares: the time grid, the horizon and the label rule.

Torch-free and import-free, so the simulator, the model, the nodes and the tools all import it and
none of them defines these again (docs/reference.md gives their sources).
"""
from __future__ import annotations

FRAME_DT = 0.4          # s between sampled frames: the model's observed and predicted steps
OBS_FRAMES = 8          # observed frames (1..8)
PRED_FRAMES = 12        # predicted frames (9..20)
N_FRAMES = OBS_FRAMES + PRED_FRAMES

# The causal label rule: effect sizes (m, mean over the predicted frames) and category codes, shared by
# datasets, the /crowd/causal_effects topics and the metrics.
NON_CAUSAL_MAX = 0.02   # an effect at or below this is non-causal
CAUSAL_MIN = 0.1        # an effect at or above this is causal (direct or indirect)
NON_CAUSAL, AMBIGUOUS, DIRECT_CAUSAL, INDIRECT_CAUSAL = 0, 1, 2, 3
NO_LABEL = 255          # the agent itself, or an empty slot

EGO = 0                 # the agent slot that datasets are filtered for and that training and metrics score

# How a Predictor estimates effects (model/predictor.py, docs/interfaces.md "Effect estimators"):
# "removal" forecasts again with each agent's history deleted (the paper's estimator), "head" asks the
# model's learned effect head in the forecasts' own pass, "model" the head where the model has one.
EFFECT_ESTIMATORS = ("model", "removal", "head")
EFFECT_ESTIMATOR_HELP = ("how effects are estimated: model (the model's own way: its effect head if it has one), "
                         "removal (forecast again without each agent, the paper's), head (the learned effect head)")

# The predictor node's and the demo's model: the one with a learned effect head, whose effects follow the
# present-removal truth far closer than removing each agent from the ranking model does (its scores:
# models/synthetic_effect_head.md; the history: docs/results.md, "Causal effects online").
DEFAULT_MODEL = "synthetic_effect_head"

# `bag play --clock`: /clock ticks per wall second between messages, as ros2 bag play's default
# (nodes/bag_player.py says why they follow the wall clock).
PLAY_CLOCK_HZ = 40.0
# The most channels the effect head's prior gives (sim/prior.py; ModelConfig.effect_prior): three rollout
# guesses of the effect, then whether j looks direct for i (a neighbour in the observed frames or the rollout).
PRIOR_CHANNELS = 4
# The rules by which the prior's rollout picks each agent's heading (sim/headings.goal_heading).
HEADING_RULES = ("displacement", "full_speed", "learned")
