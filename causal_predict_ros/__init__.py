"""causal_predict_ros: pedestrian forecasts with per-neighbour causal effects."""

__all__ = ["Predictor"]


def __getattr__(name):
    # Importing the package stays light (no torch) for the simulator and the command line.
    if name == "Predictor":
        from .model.predictor import Predictor
        return Predictor
    raise AttributeError(name)
