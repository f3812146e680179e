"""Training configuration: one file per method (configs/*.yaml), every field checked on load."""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

from ..errors import ConfigError
from ..model.autobots import ModelConfig

METHODS = ("baseline", "augment", "contrastive", "ranking", "counterfactual")


@dataclass
class TrainConfig:
    method: str = "baseline"
    train_data: str = "data/open_area_train"
    val_data: str = "data/open_area_val"
    init: str | None = None              # checkpoint to fine-tune from (weights only)
    epochs: int = 10
    batch_size: int = 16
    lr: float = 7.5e-4
    weight_decay: float = 0.0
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
    late_start_prob: float = 0.0          # share of neighbours whose track starts late (loop.late_starts)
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


def _check(cfg: TrainConfig) -> TrainConfig:
    if cfg.method not in METHODS:
        raise ConfigError(f"method must be one of {', '.join(METHODS)}, not {cfg.method!r}")
    if cfg.select_on not in ("ade", "ace"):
        raise ConfigError(f"select_on must be ade or ace, not {cfg.select_on!r}")
    for name in ("epochs", "batch_size", "threads", "val_scenes"):
        if not isinstance(getattr(cfg, name), int) or getattr(cfg, name) < 1:
            raise ConfigError(f"{name} must be a positive integer, not {getattr(cfg, name)!r}")
    for name in ("keep_epochs", "freeze_projection", "ranking_relative", "compare_without_dropout"):
        if not isinstance(getattr(cfg, name), bool):
            raise ConfigError(f"{name} must be true or false, not {getattr(cfg, name)!r}")
    for name in ("effect_weight", "effect_head_weight", "effect_head_log_weight"):
        if not isinstance(getattr(cfg, name), (int, float)) or getattr(cfg, name) < 0:
            raise ConfigError(f"{name} must be a number of at least 0, not {getattr(cfg, name)!r}")
    if cfg.effect_head_weight > 0 and not cfg.model.effect_head:
        raise ConfigError("effect_head_weight needs a model with an effect head (model: effect_head: WIDTH)")
    for name in ("lr", "regulariser_weight", "temperature", "ade_fde_weight"):
        if not isinstance(getattr(cfg, name), (int, float)) or getattr(cfg, name) <= 0:
            raise ConfigError(f"{name} must be a positive number, not {getattr(cfg, name)!r}")
    if not isinstance(cfg.late_start_prob, (int, float)) or not 0 <= cfg.late_start_prob <= 1:
        raise ConfigError(f"late_start_prob must be between 0 and 1, not {cfg.late_start_prob!r}")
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
