"""The simulation core: pure NumPy, imports no RL framework."""

from .dynamics import BatchedSim, StepResult
from .layout import Layout, compile_layout, random_positions
from .observe import GridObserver, PaperObserver, make_observer
from .params import SystemParams

__all__ = [
    "BatchedSim", "StepResult", "Layout", "compile_layout", "random_positions",
    "GridObserver", "PaperObserver", "make_observer", "SystemParams",
]
