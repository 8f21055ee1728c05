"""Pedestrian IMU simulator: realistic phone recordings with exact ground truth, written in RoNIN's layout.

Pipeline: :mod:`planner` (path of straight walks, curves, turns, side steps, stops) -> :mod:`body` (trunk
motion with step-synchronous gait terms) -> :mod:`placements` (where the phone is) -> :mod:`sensors` (true
derivatives, then phone-grade sensor errors) -> :mod:`writer` (RoNIN folders) and :mod:`dataset` (split lists).
"""

from imot.data.simulator.config import PLACEMENTS, SimConfig, Subject, sample_subject
from imot.data.simulator.dataset import assign_placements, assign_splits, simulate_dataset
from imot.data.simulator.recording import Recording, sequence_name, simulate_recording, simulate_sequence
from imot.data.simulator.writer import write_ronin

__all__ = [
    "PLACEMENTS",
    "Recording",
    "SimConfig",
    "Subject",
    "assign_placements",
    "assign_splits",
    "sample_subject",
    "sequence_name",
    "simulate_dataset",
    "simulate_recording",
    "simulate_sequence",
    "write_ronin",
]
