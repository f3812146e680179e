"""Options that several subcommands share."""
from ..constants import EFFECT_ESTIMATORS as ESTIMATORS

__all__ = ["ESTIMATORS", "ESTIMATOR_HELP"]

ESTIMATOR_HELP = ("how effects are estimated: model (the model's own way: its effect head if it has one), removal "
                  "(forecast again without each agent, the paper's), head (the learned effect head)")
