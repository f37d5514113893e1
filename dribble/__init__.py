"""dribble: decentralized reinforcement learning of robot-soccer ball dribbling, on Hydra.

``from dribble import time_to_threshold`` gives the paper's time to threshold on mean curves of
your own (:func:`dribble.thresholds.time_to_threshold`); it is imported when first asked for, so
that ``import dribble`` stays light.
"""
__version__ = "0.1.0"
__all__ = ["time_to_threshold"]


def __getattr__(name: str):
    if name == "time_to_threshold":
        from .thresholds import time_to_threshold

        return time_to_threshold
    raise AttributeError(f"module 'dribble' has no attribute {name!r}")
