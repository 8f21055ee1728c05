"""Co-training: every training epoch draws a fixed share of its windows from a second dataset.

Why: with a user's two or three recordings, a network fine-tuned from simulator pre-training is trained on the
real windows alone to the end, which may wash out what the simulated walks taught it, and a network trained on
the real windows alone has seen one person's two walks. Mixing the simulated windows into every epoch keeps both
in view at once (co-training; rehearsal when the network starts from the simulator pre-training). Measured on two
OxIOD walks (docs/results/robustness, fine-tuning), simulated walks of every placement mixed in are worse than
either; only held walks at the real walker's pace help (with turns), which is how ``imot recipe`` uses it.
The share is of the epoch's windows, not of the files: the user's walks are each seen once an epoch, as without
the mix, and ``share / (1 - share)`` times as many windows are drawn from the mixed-in set (a new draw each epoch,
without repeats until that set runs out), so a simulated set a hundred times larger than the user's does not
drown it.

The validation list stays the user's alone: the checkpoint is chosen on the recordings the network is for.
"""

from __future__ import annotations

import numpy as np

from imot.data.errors import DataError
from imot.data.windows import BatchWindows, WindowDataset
from imot.features import rates_match


class MixedWindows(BatchWindows):
    """The windows of ``primary`` (all of them, each epoch) and a share of windows drawn from ``mix``.

    Indices ``0 .. len(primary) - 1`` are the primary windows; the rest are the epoch's draw from ``mix``, a
    permutation fixed by (seed, epoch), so a resumed run repeats it.
    """

    def __init__(self, primary: WindowDataset, mix: WindowDataset, share: float, seed: int = 0) -> None:
        if not 0.0 < share < 1.0:
            raise ValueError(f"share of mixed-in windows must be in (0, 1), got {share!r}")
        if not rates_match(primary.rate_hz, mix.rate_hz):
            raise DataError(mix.names[0], f"mixed-in recordings are at {mix.rate_hz:g} Hz and the training ones "
                            f"at {primary.rate_hz:g} Hz; windows of one length need one rate (simulate at "
                            f"the training rate: imot simulate --rate)")
        if mix.window != primary.window or mix.per_frame_targets != primary.per_frame_targets:
            raise ValueError("the mixed-in windows must have the training windows' length and target kind")
        self.primary, self.mix, self.seed = primary, mix, int(seed)
        self.n_primary = len(primary)
        self.n_mix = max(1, int(round(self.n_primary * share / (1.0 - share))))
        self.set_epoch(0)

    def __len__(self) -> int:
        return self.n_primary + self.n_mix

    def set_epoch(self, epoch: int) -> None:
        """New shifts, yaws and augmentations in both sets, and a new draw from the mixed-in one."""
        self.epoch = int(epoch)
        self.primary.set_epoch(epoch)
        self.mix.set_epoch(epoch)
        order = np.random.default_rng([self.seed, self.epoch, 0x4D4958]).permutation(len(self.mix))
        self._drawn = np.resize(order, self.n_mix)  # repeats only when the mixed-in set is smaller than the draw

    def get_batch(self, indices: np.ndarray | list[int]) -> tuple[np.ndarray, np.ndarray]:
        """Features and targets of windows ``indices``, as :meth:`WindowDataset.get_batch`, in their order."""
        idx = np.asarray(indices, dtype=np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= len(self)):
            raise IndexError(f"window index out of range 0..{len(self) - 1}")
        from_mix = idx >= self.n_primary
        xp, yp = self.primary.get_batch(idx[~from_mix])  # either may be empty
        xm, ym = self.mix.get_batch(self._drawn[idx[from_mix] - self.n_primary])
        x = np.empty((idx.size, *xp.shape[1:]), dtype=np.float32)
        y = np.empty((idx.size, *yp.shape[1:]), dtype=np.float32)
        x[~from_mix], y[~from_mix], x[from_mix], y[from_mix] = xp, yp, xm, ym
        return x, y
