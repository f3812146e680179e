"""Training configuration: one file per method (configs/*.yaml), every field checked on load."""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

from ..constants import AMBIGUOUS, DIRECT_CAUSAL, INDIRECT_CAUSAL, OBS_FRAMES
from ..errors import ConfigError
from ..model.autobots import ModelConfig

METHODS = ("baseline", "vanilla", "augment", "contrastive", "ranking", "counterfactual")
# With sim_data (sim-to-real), what each method adds to the real batch's prediction loss, from a simulated
# batch: vanilla its prediction loss, augment that and its scenes without a non-causal neighbour,
# contrastive and ranking only their regulariser; baseline nothing (it reads no simulated data).
SIM_TO_REAL = ("baseline", "vanilla", "augment", "contrastive", "ranking")
# The methods that read no effect labels at all (nor counterfactual scenes): a dataset of tracks trains them.
LABEL_FREE = ("baseline", "vanilla")
# The settings that weigh the effect head's loss on the pairs of a label category (loop.head_pair_weights);
# non-causal pairs weigh 1.
HEAD_CATEGORY_WEIGHTS = {AMBIGUOUS: "effect_head_ambiguous_weight", DIRECT_CAUSAL: "effect_head_direct_weight",
                         INDIRECT_CAUSAL: "effect_head_indirect_weight"}


@dataclass
class TrainConfig:
    method: str = "baseline"
    train_data: str = "data/open_area_train"
    val_data: str = "data/open_area_val"
    init: str | None = None              # checkpoint to fine-tune from (weights only)
    # Sim-to-real: train_data is real (no labels needed) and every step also draws sim_batch_size scenes
    # of this simulated, labelled dataset for the method's part of the loss (SIM_TO_REAL)
    sim_data: str | None = None
    sim_batch_size: int = 8
    epochs: int = 10
    batch_size: int = 16
    lr: float = 7.5e-4
    weight_decay: float = 0.0
    lr_schedule: str = "constant"          # or cosine: lr down to lr * lr_final_ratio over the epochs
    lr_final_ratio: float = 0.05
    grad_clip: float = 1.0
    ade_fde_weight: float = 100.0
    regulariser_weight: float = 1000.0
    effect_weight: float = 0.0            # counterfactual only: weight of losses.effect_loss (its reg_loss)
    cf_per_scene: int = 8                 # counterfactuals of the ego per scene for the regulariser
    temperature: float = 0.2
    margin: float = 0.001
    pair_min_gap: float = 0.2
    pair_max_gap: float = 0.5
    # contrastive/ranking: keep the projection head at its initial weights, so that the regulariser can
    # only be met by the encoder (a trained head meets the ranking hinge by shrinking every distance)
    freeze_projection: bool = False
    ranking_relative: bool = False        # ranking: hinge on distances over their scene's mean (losses.ranking_hinge)
    # contrastive/ranking: the ego's factual and counterfactual embeddings that the regulariser compares
    # from passes without dropout, so that they differ by the removal alone (the prediction loss keeps it)
    compare_without_dropout: bool = False
    # Any method: weight of the effect head's loss (losses.effect_head_loss) against every labelled pair's
    # present-removal effect; needs a model with an effect head (model: effect_head: WIDTH) and labels
    effect_head_weight: float = 0.0
    effect_head_log_weight: float = 0.0   # the head loss's log-space term (losses.effect_head_loss)
    # The head loss's weights on the pairs of each label category against the non-causal pairs' 1: the
    # category ACEs are means over pairs chosen by their true effect, and a loss dominated by the
    # many non-causal pairs shrinks what it cannot tell apart from them (loop.head_pair_weights)
    effect_head_ambiguous_weight: float = 1.0
    effect_head_direct_weight: float = 1.0
    effect_head_indirect_weight: float = 1.0
    # The effect head's learning rate as a multiple of lr (the schedule scales both): a head grown or new
    # beside a trained forecaster can learn faster than the forecaster may move
    effect_head_lr_scale: float = 1.0
    # The head's rollout prior from the tracks up to this many frames (drawn per batch, 0 included)
    # before the present, as the predictor node hands it a prior computed beside the forecasts. (The
    # window then has 8 - lag frames, where the node's had 8: a training scene has no earlier ones.)
    effect_prior_lag: int = 0
    late_start_prob: float = 0.0          # share of neighbours whose track starts late (loop.late_starts)
    mirror_prob: float = 0.0              # share of scenes with a prediction loss mirrored (loop.scene_factors)
    # Scenes with a prediction loss scaled by a factor drawn from [1/scale_range, scale_range]
    # (loop.scene_factors); 1: none. Only where nothing reads those scenes' effect labels (no loss, and
    # no threshold choosing their counterfactuals), since the labels are not scaled with the tracks.
    scale_range: float = 1.0
    # A windows dataset (bag convert, ethucy prepare) trains on one scene per window rather than one per
    # complete agent: the same targets (every agent is one), a fraction of the passes
    one_scene_per_window: bool = False
    # With one_scene_per_window: a window with more observed agents is several scenes, each a complete
    # agent and its nearest (sim.dataset.scenes_of_windows), so that no pass costs N^2 of a whole crowd
    max_scene_agents: int | None = None
    size_buckets: bool = False            # batches of scenes of similar size (train.data.batches)
    max_train_scenes: int | None = None
    val_scenes: int = 500
    select_on: str = "ade"                # validation metric that picks best.pt: ade or ace
    keep_epochs: bool = False             # also save each epoch's model as epoch_K.pt
    seed: int = 0
    threads: int = 1
    model: ModelConfig = field(default_factory=ModelConfig)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["model"] = self.model.to_dict()
        return d


def category_weighted(cfg: TrainConfig) -> list[str]:
    """The category weights of the effect head's loss that this config sets away from 1."""
    return [name for name in HEAD_CATEGORY_WEIGHTS.values() if getattr(cfg, name) != 1]


def _check(cfg: TrainConfig) -> TrainConfig:
    if cfg.method not in METHODS:
        raise ConfigError(f"method must be one of {', '.join(METHODS)}, not {cfg.method!r}")
    if cfg.lr_schedule not in ("constant", "cosine"):
        raise ConfigError(f"lr_schedule must be constant or cosine, not {cfg.lr_schedule!r}")
    if not isinstance(cfg.lr_final_ratio, (int, float)) or not 0 <= cfg.lr_final_ratio <= 1:
        raise ConfigError(f"lr_final_ratio must be between 0 and 1, not {cfg.lr_final_ratio!r}")
    if cfg.select_on not in ("ade", "ace"):
        raise ConfigError(f"select_on must be ade or ace, not {cfg.select_on!r}")
    if cfg.max_scene_agents is not None and (not isinstance(cfg.max_scene_agents, int) or cfg.max_scene_agents < 2
                                             or not cfg.one_scene_per_window):
        raise ConfigError(f"max_scene_agents must be an integer of at least 2, with one_scene_per_window; "
                          f"got {cfg.max_scene_agents!r}")
    if cfg.one_scene_per_window and cfg.select_on != "ade":
        raise ConfigError("one_scene_per_window validates on every agent's ADE: select_on must be ade")
    if cfg.method == "vanilla" and not cfg.sim_data:
        raise ConfigError("method vanilla is sim-to-real: it needs sim_data (a simulated dataset)")
    if cfg.sim_data and cfg.method not in SIM_TO_REAL:
        raise ConfigError(f"with sim_data the method must be one of {', '.join(SIM_TO_REAL)}, not {cfg.method!r}")
    if cfg.sim_data and cfg.method == "baseline":
        raise ConfigError("baseline trains on the real data alone: leave sim_data out")
    if cfg.sim_data and cfg.effect_head_weight > 0:
        raise ConfigError("effect_head_weight needs labelled training data; sim-to-real's real data has none")
    for name in ("epochs", "batch_size", "threads", "val_scenes", "sim_batch_size"):
        if not isinstance(getattr(cfg, name), int) or getattr(cfg, name) < 1:
            raise ConfigError(f"{name} must be a positive integer, not {getattr(cfg, name)!r}")
    for name in ("keep_epochs", "freeze_projection", "ranking_relative", "compare_without_dropout",
                 "one_scene_per_window", "size_buckets"):
        if not isinstance(getattr(cfg, name), bool):
            raise ConfigError(f"{name} must be true or false, not {getattr(cfg, name)!r}")
    for name in ("effect_weight", "effect_head_weight", "effect_head_log_weight", *HEAD_CATEGORY_WEIGHTS.values()):
        if not isinstance(getattr(cfg, name), (int, float)) or getattr(cfg, name) < 0:
            raise ConfigError(f"{name} must be a number of at least 0, not {getattr(cfg, name)!r}")
    weighted = category_weighted(cfg)
    if weighted and not cfg.effect_head_weight > 0:
        raise ConfigError(f"{', '.join(weighted)} weigh the effect head's loss: set effect_head_weight too")
    if cfg.effect_head_weight > 0 and not cfg.model.effect_head:
        raise ConfigError("effect_head_weight needs a model with an effect head (model: effect_head: WIDTH)")
    lag = cfg.effect_prior_lag
    if isinstance(lag, bool) or not isinstance(lag, int) or not 0 <= lag < OBS_FRAMES - 1:
        raise ConfigError(f"effect_prior_lag must be a whole number of frames from 0 to {OBS_FRAMES - 2}, "
                          f"not {cfg.effect_prior_lag!r}")
    if lag and not (cfg.effect_head_weight > 0 and cfg.model.effect_prior):
        raise ConfigError("effect_prior_lag needs a head that reads a prior and trains (model: effect_prior, "
                          "effect_head_weight)")
    if cfg.effect_head_lr_scale != 1 and not cfg.model.effect_head:
        raise ConfigError("effect_head_lr_scale needs a model with an effect head (model: effect_head: WIDTH)")
    for name in ("lr", "regulariser_weight", "temperature", "ade_fde_weight", "effect_head_lr_scale"):
        if not isinstance(getattr(cfg, name), (int, float)) or getattr(cfg, name) <= 0:
            raise ConfigError(f"{name} must be a positive number, not {getattr(cfg, name)!r}")
    for name in ("late_start_prob", "mirror_prob"):
        if not isinstance(getattr(cfg, name), (int, float)) or not 0 <= getattr(cfg, name) <= 1:
            raise ConfigError(f"{name} must be between 0 and 1, not {getattr(cfg, name)!r}")
    # (4: a crowd four times larger walks at 5 m/s; anything beyond is not a pedestrian's scene.)
    if isinstance(cfg.scale_range, bool) or not isinstance(cfg.scale_range, (int, float)) \
            or not 1 <= cfg.scale_range <= 4:
        raise ConfigError(f"scale_range must be a number from 1 (off) to 4, not {cfg.scale_range!r}")
    # The scaled scenes are train_data's: with sim_data, contrastive and ranking read the simulated ones' labels.
    labels_read = cfg.effect_head_weight > 0 or (cfg.method not in LABEL_FREE and (
        cfg.method in ("augment", "counterfactual") or not cfg.sim_data))
    if cfg.scale_range > 1 and labels_read:
        raise ConfigError("scale_range scales tracks, not effect labels: it needs a method that reads no labels "
                          "of the scaled scenes (baseline, vanilla, or contrastive/ranking with sim_data) and no "
                          "effect head loss")
    return cfg


def from_dict(d: dict, source: str = "config") -> TrainConfig:
    if not isinstance(d, dict):
        raise ConfigError(f"{source}: expected a mapping of settings")
    known = {f.name for f in fields(TrainConfig)}
    unknown = sorted(set(d) - known)
    if unknown:
        raise ConfigError(f"{source}: unknown setting(s) {', '.join(unknown)}")
    d = dict(d)
    try:
        model = ModelConfig.from_dict(d.pop("model", {}) or {})
    except ConfigError as e:
        raise ConfigError(f"{source}: {e}") from None
    return _check(TrainConfig(model=model, **d))


def load(path: Path, overrides: dict | None = None) -> TrainConfig:
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such config file")
    text = path.read_text()
    try:
        if path.suffix in (".yaml", ".yml"):
            import yaml
            d = yaml.safe_load(text)
        else:
            d = json.loads(text)
    except Exception as e:  # yaml and json raise their own error types
        raise ConfigError(f"{path}: cannot parse ({type(e).__name__}: {str(e).splitlines()[0]})") from None
    if d is None:
        d = {}
    if not isinstance(d, dict):
        raise ConfigError(f"{path}: expected a mapping of settings")
    return from_dict({**d, **(overrides or {})}, str(path))
