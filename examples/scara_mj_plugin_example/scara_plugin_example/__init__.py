"""An out-of-tree plug-in for scara_mj (see README.md): a controller and a trajectory type,
registered through entry points when the package is installed."""

from .circle import CIRCLE, CircleSegment
from .controller import FeedforwardPD, feedforward_pd_kernel

__all__ = ["FeedforwardPD", "feedforward_pd_kernel", "CIRCLE", "CircleSegment"]
