"""Training: typed config, the one engine for every network (DDP-aware, resumable), atomic checkpoints.

The names below are imported when first used (:mod:`imot.lazy`): the command line's parser reads
:mod:`imot.training.checks` without importing torch.
"""

from imot.lazy import lazy_attributes

_WHERE = {
    "CheckpointError": "imot.training.checkpoint",
    "load_checkpoint": "imot.training.checkpoint",
    "load_model_from_run": "imot.training.checkpoint",
    "RunConfig": "imot.training.config",
    "TrainConfig": "imot.training.config",
    "resolve_run_config": "imot.training.config",
    "TrainedRun": "imot.training.engine",
    "fit": "imot.training.engine",
    "load_run_config": "imot.training.engine",
    "train": "imot.training.engine",
}
__all__ = sorted(_WHERE)
__getattr__, __dir__ = lazy_attributes(__name__, _WHERE)
