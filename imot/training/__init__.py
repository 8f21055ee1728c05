"""Training: typed config, the one engine for every network (DDP-aware, resumable), atomic checkpoints.

The names below are imported when first used (:mod:`imot.lazy`): the command line's parser reads
:mod:`imot.training.checks` without importing torch.
"""

from imot.lazy import lazy_attributes

_MODULES = {
    "imot.training.checkpoint": ("CheckpointError", "load_checkpoint", "load_model_from_run"),
    "imot.training.config": ("RunConfig", "TrainConfig", "resolve_run_config"),
    "imot.training.engine": ("TrainedRun", "fit", "load_run_config", "train"),
}
__getattr__, __dir__, __all__ = lazy_attributes(__name__, _MODULES)
