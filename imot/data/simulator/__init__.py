"""Pedestrian IMU simulator: realistic phone recordings with exact ground truth, written in RoNIN's layout.

Pipeline: :mod:`planner` (path of straight walks, curves, turns, side steps, stops) -> :mod:`body` (trunk
motion with step-synchronous gait terms) -> :mod:`placements` (where the phone is) -> :mod:`sensors` (true
derivatives, then phone-grade sensor errors) -> :mod:`writer` (RoNIN folders) and :mod:`dataset` (split lists).
The names below are imported when first used (:mod:`imot.lazy`), so that :mod:`.config` alone stays light.
"""

from imot.lazy import lazy_attributes

_WHERE = {
    "PLACEMENTS": "imot.data.simulator.config",
    "SimConfig": "imot.data.simulator.config",
    "Subject": "imot.data.simulator.config",
    "sample_subject": "imot.data.simulator.config",
    "assign_placements": "imot.data.simulator.dataset",
    "assign_splits": "imot.data.simulator.dataset",
    "simulate_dataset": "imot.data.simulator.dataset",
    "Recording": "imot.data.simulator.recording",
    "sequence_name": "imot.data.simulator.recording",
    "simulate_recording": "imot.data.simulator.recording",
    "simulate_sequence": "imot.data.simulator.recording",
    "write_ronin": "imot.data.simulator.writer",
}
__all__ = sorted(_WHERE)
__getattr__, __dir__ = lazy_attributes(__name__, _WHERE)
