"""The in-process lockstep flight lives in experiments/inprocess.py (`booster compare` flies it too)."""

from experiments.inprocess import AUTOSTART_S, InProcessRun, fly_inprocess

__all__ = ["AUTOSTART_S", "InProcessRun", "fly_inprocess"]
