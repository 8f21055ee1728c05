"""Pedestrian IMU simulator: realistic phone recordings with exact ground truth, written in RoNIN's layout.

Pipeline: :mod:`planner` (path of straight walks, curves, turns, side steps, stops) -> :mod:`body` (trunk
motion with step-synchronous gait terms) -> :mod:`placements` (where the phone is) -> :mod:`sensors` (true
derivatives, then phone-grade sensor errors) -> :mod:`writer` (RoNIN folders) and :mod:`dataset` (split lists).
The names below are imported when first used (:mod:`imot.lazy`), so that :mod:`.config` alone stays light.
"""

from imot.lazy import lazy_attributes

_MODULES = {
    "imot.data.simulator.config": ("PLACEMENTS", "SimConfig", "Subject", "sample_subject"),
    "imot.data.simulator.dataset": ("assign_placements", "assign_splits", "simulate_dataset"),
    "imot.data.simulator.recording": ("Recording", "sequence_name", "simulate_recording", "simulate_sequence"),
    "imot.data.simulator.writer": ("write_ronin",),
}
__getattr__, __dir__, __all__ = lazy_attributes(__name__, _MODULES)
