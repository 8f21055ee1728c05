"""Streaming (online) odometry: IMU samples in, positions out, equal to the batch path's trajectory.

:class:`StreamingOdometer` takes samples as they come, in chunks of any size (arrays of t, gyro, acc and the
device-to-global quaternion), rotates them to the global frame exactly as the batch path does
(:func:`imot.data.sequence.global_features`: quaternions normalised, :func:`imot.rotations.rotate`, float32),
keeps the last samples in a preallocated ring buffer, and runs the network on every window the batch path
(:func:`imot.evaluation.inference.predict_windows`) would run: starts ``0, stride, 2 stride, ...``.

What it emits, and why it equals ``imot predict``: a window's average velocity belongs to its centre
c = s + T/2, and the batch reconstruction (:mod:`imot.evaluation.reconstruct`) interpolates
the velocities linearly between neighbouring centres and integrates them with the trapezoidal rule on the real
timestamps. The position at frame e = floor(c) therefore depends only on the predictions up to this window, so
each prediction emits one :class:`Fix`: the position at frame e (the window's centre for even T), computed by
integrating frames e_prev+1 .. e with the same interpolation and the same rule. The batch trajectory at those
frames is reproduced up to float rounding (summation order). :meth:`finish` adds what the batch path does at
the end of a recording: a last window ending at the last frame (when the stride does not land there) and the
position at the last frame with the last velocity held (docs/design.md#trajectory-reconstruction).

Latency: a window is predicted as soon as its last sample arrives, and its fix is for its centre, so a fix
describes the motion T/2 samples (half a window: 0.5 s at T = 1 s) before the newest sample, plus the
network's compute time. Emitting the newest frame instead would need extrapolation and would no longer equal
the batch trajectory. Memory is bounded: a ring of T + stride samples and at most ``max_batch`` pending windows,
whatever the length of the stream and the size of a chunk.

Another input rate: :class:`RateMatchingOdometer` resamples the samples to the trained rate on the fly, with the
resampler ``imot predict`` uses (:mod:`imot.data.resample`), so both still give the same trajectory.

Only window models (``target_kind = "window"``) stream; per-frame sequence models (RoNIN LSTM/TCN) are
evaluated offline by the batch path's overlapping-window scheme, which looks T/2 ahead of every frame anyway.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from imot import rotations
from imot.data.errors import DataError
from imot.data.resample import PROBE, Resampler, check_resamplable, describe, measured_rate, needs_resampling
from imot.data.sequence import ACC_LIMIT, GYRO_LIMIT, MAX_GAP_SAMPLES, check_conventions
from imot.features import rates_match


@dataclass(frozen=True)
class Fix:
    """One emitted estimate: position (x, y) [m] and velocity [m/s] at sample ``frame`` (time ``t`` [s])."""

    frame: int
    t: float
    x: float
    y: float
    vx: float
    vy: float


class StreamError(ValueError):
    """A chunk of samples the odometer cannot use; ``index`` is the offending sample's index in the chunk.

    ``kind`` is ``"gap"`` for a timestamp that jumps forward by more than :data:`MAX_GAP_SAMPLES` periods: one
    such sample is a corrupt time, but a stream whose following samples jump too has a real gap (fatal for the
    caller, as the batch path refuses it).
    """

    def __init__(self, message: str, index: int, kind: str = "sample") -> None:
        super().__init__(message)
        self.index = index
        self.kind = kind


class RateError(ValueError):
    """The stream's sample rate is not the one the network was trained at (fatal: every window would be off)."""


class ConventionError(ValueError):
    """The first window breaks a convention (accelerometer sign, quaternion order, gyro units): fatal."""


class StreamingOdometer:
    """Online trajectory from a window network (PyTorch module or :class:`imot.deploy.onnx_runtime.OnnxModel`).

    Args:
        predictor: a network under the model contract: ``predictor(x (B, 6, T) tensor)["vel"]`` -> (B, 2).
        window: T [samples], the trained window length.
        stride: samples between predictions (the batch path's ``eval_stride``).
        rate_hz: the trained sample rate; the first window's measured rate must be within 2 % of it.
        start_pos: position at the first sample (the batch path starts ``imot predict`` at the origin).
        max_batch: windows predicted together when one chunk completes several (bounded memory).
        align_heading: turn the output so that the device heading at the first sample points along +x, as
            ``imot predict --align-heading`` does (yaw of the first float32 quaternion).
    """

    def __init__(self, predictor, window: int, stride: int, rate_hz: float, start_pos=(0.0, 0.0),
                 max_batch: int = 64, align_heading: bool = False) -> None:
        if getattr(predictor, "target_kind", "window") != "window":
            raise ValueError("the streaming odometer needs a window model (target_kind 'window'); per-frame "
                             "sequence models are evaluated by the batch path (imot predict)")
        if window < 2 or stride < 1 or max_batch < 1:
            raise ValueError(f"need window >= 2, stride >= 1, max_batch >= 1; got {window}, {stride}, {max_batch}")
        self.predictor, self.window, self.stride, self.rate_hz = predictor, int(window), int(stride), float(rate_hz)
        self.max_batch = int(max_batch)
        self.cap = self.window + self.stride  # ring: one window plus the frames back to the previous centre
        self._feat = np.zeros((self.cap, 6), dtype=np.float32)
        self._t = np.zeros(self.cap, dtype=np.float64)
        self._batch = np.zeros((self.max_batch, 6, self.window), dtype=np.float32)
        self._raw = np.zeros((self.window, 11))  # t, gyro, acc, quaternion of the first window
        self._pending: list[tuple[int, np.ndarray]] = []  # (window start, timestamps e_prev .. e + 1)
        self._start = np.asarray(start_pos, dtype=np.float64).reshape(-1)[:2].copy()
        self.align_heading = bool(align_heading)
        self.reset_state()

    def reset_state(self) -> None:
        """Forget the stream (a new recording starts at ``start_pos``)."""
        self.n_seen = 0  # samples received
        self.n_windows = 0  # regular windows started at k * stride that have been queued
        self._pending.clear()
        self._last_t = -np.inf
        self._pos = self._start.copy()  # position at frame self._e
        self._e = -1  # frame of the last fix
        self._v_frame = np.zeros(2)  # per-frame velocity at frame self._e
        self._tc = 0.0  # timestamp of the last window centre
        self._v = np.zeros(2)  # last window velocity
        self._last_start = -1
        self.heading = 0.0  # yaw [rad] the output is turned back by (with align_heading)
        self.finished = False

    # ----------------------------------------------------------------------------------------------------------
    def _centre(self, start: int) -> float:
        return start + self.window / 2.0

    def _write(self, t: np.ndarray, feat: np.ndarray) -> None:
        idx = np.arange(self.n_seen, self.n_seen + t.shape[0]) % self.cap
        self._t[idx] = t
        self._feat[idx] = feat
        self.n_seen += t.shape[0]

    def _queue(self, start: int) -> list[Fix]:
        """Copy window ``start .. start + T - 1`` and the timestamps its fix needs out of the ring."""
        rows = np.arange(start, start + self.window) % self.cap
        self._batch[len(self._pending)] = self._feat[rows].T
        e = int(np.floor(self._centre(start)))
        first = 0 if self._last_start < 0 else int(np.floor(self._centre(self._last_start)))
        self._pending.append((start, self._t[np.arange(first, e + 2) % self.cap].copy()))
        self._last_start = start
        return self._flush() if len(self._pending) == self.max_batch else []

    def _flush(self) -> list[Fix]:
        """Predict the pending windows in one batch and integrate each one's fix, in order."""
        k = len(self._pending)
        if k == 0:
            return []
        with torch.no_grad():
            vel = self.predictor(torch.from_numpy(self._batch[:k]))["vel"]
        vel = np.asarray(vel.float().cpu().numpy() if isinstance(vel, torch.Tensor) else vel, dtype=np.float64)
        fixes = [self._integrate(start, ts, vel[i]) for i, (start, ts) in enumerate(self._pending)]
        self._pending.clear()
        return fixes

    def _integrate(self, start: int, ts: np.ndarray, v: np.ndarray) -> Fix:
        """Advance the position to frame e = floor(centre) with the batch reconstruction's rules."""
        c = self._centre(start)
        e = int(np.floor(c))
        tc = ts[-2] + (c - e) * (ts[-1] - ts[-2])  # the centre's timestamp (interpolated for odd T)
        if self._e < 0:  # first window: its velocity is held from frame 0 to the centre
            frames_v = np.repeat(v[None], e + 1, axis=0)
            self._pos = self._start.copy()
            seg_t, v_prev_frame = ts[: e + 1], v
        else:
            seg_t = ts[:-1]  # frames e_prev .. e
            w = (seg_t[1:] - self._tc) / (tc - self._tc)  # linear between the two centres (np.interp segment)
            frames_v = np.concatenate([self._v_frame[None], self._v[None] + w[:, None] * (v - self._v)[None]])
            v_prev_frame = frames_v[-1]
        steps = 0.5 * (frames_v[1:] + frames_v[:-1]) * np.diff(seg_t)[:, None]
        self._pos = self._pos + steps.sum(axis=0)
        self._e, self._tc, self._v, self._v_frame = e, tc, v, v_prev_frame
        return self._fix(e, float(seg_t[-1]), self._pos, v_prev_frame)

    def _fix(self, frame: int, t: float, pos: np.ndarray, vel: np.ndarray) -> Fix:
        p, v = rotations.rotate_xy(np.stack([pos, vel]), -self.heading) if self.align_heading else (pos, vel)
        return Fix(frame, t, float(p[0]), float(p[1]), float(v[0]), float(v[1]))

    # ----------------------------------------------------------------------------------------------------------
    def push(self, t, gyro, acc, quat) -> list[Fix]:
        """Feed samples (any number, arrays (n,), (n, 3), (n, 3), (n, 4) wxyz); returns the fixes they complete.

        Raises :class:`StreamError` (with the offending sample's index in this chunk) for non-finite values,
        values beyond any phone sensor, timestamps not increasing (or jumping forward by more than
        :data:`MAX_GAP_SAMPLES` periods) across chunks and far-from-unit quaternions; :class:`RateError` for a
        rate unlike the trained one and :class:`ConventionError` for a first window that breaks the data
        conventions (:func:`imot.data.sequence.check_conventions`), both fatal.
        """
        if self.finished:
            raise RuntimeError("push() after finish(); call reset_state() for a new recording")
        t, gyro, acc, quat = as_chunk(t, gyro, acc, quat)
        n = t.shape[0]
        if n == 0:
            return []
        self._check(t, gyro, acc, quat)
        q = quat / np.linalg.norm(quat, axis=1, keepdims=True)
        feat = np.concatenate([rotations.rotate(q, gyro), rotations.rotate(q, acc)], axis=1).astype(np.float32)
        if self.n_seen == 0:
            if self.align_heading:
                self.heading = float(rotations.yaw_of(q[:1].astype(np.float32).astype(np.float64))[0])
        self._last_t = float(t[-1])
        fixes: list[Fix] = []
        i = 0
        while i < n:
            end = self.n_windows * self.stride + self.window  # exclusive end of the next regular window
            take = min(n - i, end - self.n_seen) if end > self.n_seen else 0
            if take > 0:
                if self.n_seen < self.window:  # the raw first window, for the convention check
                    k = min(take, self.window - self.n_seen)
                    self._raw[self.n_seen:self.n_seen + k] = np.column_stack(
                        [t[i:i + k], gyro[i:i + k], acc[i:i + k], q[i:i + k]])
                self._write(t[i:i + take], feat[i:i + take])
                i += take
            if self.n_seen == end:
                if self.n_windows == 0:
                    self._check_rate()
                    r = self._raw
                    self._check_first_samples(r[:, 0], r[:, 1:4], r[:, 4:7], r[:, 7:11])
                fixes += self._queue(self.n_windows * self.stride)
                self.n_windows += 1
        return fixes + self._flush()

    def finish(self) -> list[Fix]:
        """End of the recording: the batch path's last window (ending at the last sample) and the last frame."""
        if self.finished:
            return []
        self.finished = True
        n = self.n_seen
        if n < self.window:
            return []
        fixes: list[Fix] = []
        last = n - self.window
        if last > self._last_start:
            fixes += self._queue(last)
        fixes += self._flush()
        if self._e < n - 1:  # hold the last velocity to the last sample
            ts = self._t[np.arange(self._e, n) % self.cap]
            frames_v = np.repeat(self._v[None], ts.shape[0], axis=0)
            frames_v[0] = self._v_frame
            self._pos = self._pos + (0.5 * (frames_v[1:] + frames_v[:-1]) * np.diff(ts)[:, None]).sum(axis=0)
            self._e, self._v_frame = n - 1, self._v
            fixes.append(self._fix(n - 1, float(ts[-1]), self._pos, self._v))
        return fixes

    # ----------------------------------------------------------------------------------------------------------
    def _check(self, t: np.ndarray, gyro: np.ndarray, acc: np.ndarray, quat: np.ndarray) -> None:
        check_samples(t, gyro, acc, quat, self._last_t, self.rate_hz)

    def _check_rate(self) -> None:
        """The first window's median rate must match the trained rate (as the batch path requires)."""
        ts = self._t[np.arange(0, self.window) % self.cap]
        rate = 1.0 / float(np.median(np.diff(ts)))
        if not rates_match(rate, self.rate_hz):
            self.finished = True
            raise RateError(f"sample rate {rate:g} Hz differs from the {self.rate_hz:g} Hz the network was "
                            "trained at")

    def _check_first_samples(self, t: np.ndarray, gyro: np.ndarray, acc: np.ndarray, quat: np.ndarray) -> None:
        """The conventions a recording is checked for (gravity +g up, gyro vs orientation), on the first window."""
        from imot.data.errors import DataError

        try:
            check_conventions(gyro, acc, quat, t, None)
        except DataError as exc:
            self.finished = True
            raise ConventionError(str(exc)) from None

    @property
    def latency_samples(self) -> float:
        """Samples between the newest sample of a window and the frame its fix is for (T/2)."""
        return self.window / 2.0


def as_chunk(t, gyro, acc, quat) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A chunk of samples as float64 arrays t (n,), gyro (n, 3), acc (n, 3), quat (n, 4)."""
    t = np.asarray(t, dtype=np.float64).reshape(-1)
    n = t.shape[0]
    gyro, acc, quat = (np.asarray(a, dtype=np.float64).reshape(n, w) for a, w in ((gyro, 3), (acc, 3), (quat, 4)))
    return t, gyro, acc, quat


def check_samples(
    t: np.ndarray, gyro: np.ndarray, acc: np.ndarray, quat: np.ndarray, last_t: float, rate_hz: float | None = None
) -> None:
    """Raise :class:`StreamError` at the first sample that is not finite, reads beyond any phone sensor, whose
    timestamp does not increase (``last_t``: the previous chunk's last) or, given ``rate_hz``, jumps more than
    ``MAX_GAP_SAMPLES`` sample periods, or whose quaternion is far from unit norm."""
    for name, arr in (("t", t[:, None]), ("gyro", gyro), ("acc", acc), ("quaternion", quat)):
        bad = ~np.isfinite(arr).all(axis=1)
        if bad.any():
            i = int(np.argmax(bad))
            raise StreamError(f"{name} is not finite (NaN or inf)", i)
    for name, arr, limit, unit in (("acc", acc, ACC_LIMIT, "m/s^2"), ("gyro", gyro, GYRO_LIMIT, "rad/s")):
        with np.errstate(over="ignore"):  # 1e308 squared: inf, which is beyond the limit as it should be
            norm = np.linalg.norm(arr, axis=1)
        bad = norm > limit
        if bad.any():
            i = int(np.argmax(bad))
            raise StreamError(f"{name} reads {norm[i]:.4g} {unit}, beyond any phone sensor (limit {limit:g})", i)
    prev = np.concatenate([[last_t], t[:-1]])
    bad = t <= prev
    gap = (np.isfinite(prev) & ((t - prev) > MAX_GAP_SAMPLES / rate_hz) if rate_hz
           else np.zeros_like(bad))
    if bad.any() or gap.any():
        i = int(np.argmax(bad | gap))
        if bad[i]:
            raise StreamError(f"timestamp {float(t[i])!r} does not increase (previous {float(prev[i])!r})", i)
        raise StreamError(f"timestamp {float(t[i])!r} jumps {float(t[i] - prev[i]):.4g} s past the previous "
                          f"sample (more than {MAX_GAP_SAMPLES:g} samples at {rate_hz:g} Hz)", i, "gap")
    norms = np.linalg.norm(quat, axis=1)
    bad = np.abs(norms - 1.0) > 0.05
    if bad.any():
        i = int(np.argmax(bad))
        raise StreamError(f"quaternion is far from unit norm (|q| = {norms[i]:.3f})", i)


class _Wrapped:
    """What an odometer wrapping a :class:`StreamingOdometer` (or another wrapper) in ``self.odo`` passes on."""

    odo: StreamingOdometer | RateMatchingOdometer

    @property
    def rate_hz(self) -> float:
        return self.odo.rate_hz

    @property
    def n_seen(self) -> int:
        """Samples the odometer has received, at its trained rate (after resampling)."""
        return self.odo.n_seen


class RateMatchingOdometer(_Wrapped):
    """A :class:`StreamingOdometer` fed at its trained rate whatever the input's rate.

    The input rate is measured on the first ``min(PROBE, window)`` samples (the odometer could not predict
    before a window anyway, so this adds no latency): within 2 % of the trained rate the samples go straight
    through; otherwise they are resampled by :class:`imot.data.resample.Resampler`, the code ``imot predict``
    uses, so the fixes equal the batch trajectory of the resampled recording (``frame`` then counts samples at
    the trained rate). The anti-aliasing filter adds half its length of latency (about 0.19 s from 200 Hz to
    100 Hz). A rate below 0.5x the trained one raises :class:`RateError`. ``note`` says what was done once
    decided (None before).
    """

    def __init__(self, odometer: StreamingOdometer) -> None:
        self.odo = odometer
        self.probe = max(2, min(PROBE, odometer.window))
        self.note: str | None = None
        self.decided = False
        self._resampler: Resampler | None = None
        self._held: list[tuple[np.ndarray, ...]] = []
        self._n_held = 0
        self._last_t = -np.inf
        self._input_rate: float | None = None  # measured on the first samples

    @property
    def gap_rate_hz(self) -> float:
        """The rate a timestamp gap is judged at now: the input's once measured, the trained rate before."""
        return self._input_rate or self.odo.rate_hz

    def push(self, t, gyro, acc, quat) -> list[Fix]:
        """Feed samples as :meth:`StreamingOdometer.push` does (same checks, same :class:`StreamError` indices)."""
        t, gyro, acc, quat = as_chunk(t, gyro, acc, quat)
        n = t.shape[0]
        if n == 0:
            return []
        # gaps are judged at the input's rate once it is measured, at the trained rate before (a rate the input
        # may not fall below by half, so a normal step never looks like a gap); resampling would otherwise
        # interpolate across a gap, and a single absurd timestamp would pass as "increasing"
        check_samples(t, gyro, acc, quat, self._last_t, self.gap_rate_hz)
        self._last_t = float(t[-1])
        if self.decided:
            return self._forward(t, gyro, acc, quat, final=False)
        self._held.append((t, gyro, acc, quat))
        self._n_held += n
        return self._decide(final=False) if self._n_held >= self.probe else []

    def finish(self) -> list[Fix]:
        """End of the input: the resampler's tail, then the odometer's :meth:`StreamingOdometer.finish`."""
        fixes: list[Fix] = []
        if not self.decided:
            if self._n_held < 2:
                return self.odo.finish()
            fixes += self._decide(final=True)
        elif self._resampler is not None:
            fixes += self._forward(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 4)), final=True)
        return fixes + self.odo.finish()

    def _decide(self, final: bool) -> list[Fix]:
        t, gyro, acc, quat = (np.concatenate(parts) for parts in zip(*self._held, strict=True))
        self._held, self.decided = [], True
        rate = measured_rate(t, self.probe)
        self._input_rate = rate
        if needs_resampling(rate, self.odo.rate_hz):
            try:
                check_resamplable(rate, self.odo.rate_hz)
            except DataError as exc:
                self.odo.finished = True
                raise RateError(exc.problem) from None
            self._resampler = Resampler(rate, self.odo.rate_hz, 6, 0, 4)
            self.note = describe(rate, self.odo.rate_hz)
        return self._forward(t, gyro, acc, quat, final)

    def _forward(self, t, gyro, acc, quat, final: bool) -> list[Fix]:
        if self._resampler is None:
            return self.odo.push(t, gyro, acc, quat)
        tk, f, _, q = self._resampler.push(t, np.concatenate([gyro, acc], axis=1), None, quat, final=final)
        return self.odo.push(tk, f[:, :3], f[:, 3:], q) if tk.size else []


class HeadingCorrectingOdometer(_Wrapped):
    """An odometer fed orientations whose heading is corrected on the fly (:class:`imot.data.heading.HeadingTracker`).

    ``heading``: ``"gyro"`` re-propagates the orientation's heading with the gyroscope, ``"magnetometer"`` also
    holds it to the magnetometer samples passed to :meth:`push` (device frame, any unit): the corrections of
    the CSV reader's ``heading`` option, so ``imot stream --heading H`` gives the trajectory of
    ``imot predict --reader-options '{"heading": "H"}'``. The magnetometer heading needs the field's reference
    over its first seconds, so those samples reach the odometer together once the reference is known (the
    first fix comes that much later; nothing else is delayed). Samples are checked here with the odometer's
    own rules before they are held, so a :class:`StreamError`'s index is still the sample's index in the chunk.
    """

    def __init__(self, odometer: RateMatchingOdometer, heading: str, cfg=None) -> None:
        from imot.data.heading import HeadingTracker

        self.odo, self.heading = odometer, heading
        self.tracker = HeadingTracker(heading, cfg)
        self._held: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # (t, gyro, acc) not yet released
        self._last_t = -np.inf

    @property
    def note(self) -> str | None:
        return self.odo.note

    def push(self, t, gyro, acc, quat, mag=None) -> list[Fix]:
        """Feed samples as :meth:`RateMatchingOdometer.push` does, with ``mag`` (n, 3) for the magnetometer."""
        t, gyro, acc, quat = as_chunk(t, gyro, acc, quat)
        n = t.shape[0]
        if n == 0:
            return []
        check_samples(t, gyro, acc, quat, self._last_t, self.odo.gap_rate_hz)
        if self.heading == "magnetometer":
            if mag is None:
                raise ValueError("the magnetometer heading needs magnetometer samples")
            mag = np.asarray(mag, dtype=np.float64).reshape(n, 3)
            bad = ~np.isfinite(mag).all(axis=1)
            if bad.any():
                raise StreamError("mag is not finite (NaN or inf)", int(np.argmax(bad)))
        self._last_t = float(t[-1])
        self._held.append((t, gyro, acc))
        return self._forward(self.tracker.push(t, gyro, quat, mag))

    def finish(self) -> list[Fix]:
        """End of the input: what the heading filter still held, then the odometer's own end."""
        return self._forward(self.tracker.finish()) + self.odo.finish()

    def _forward(self, quat: np.ndarray) -> list[Fix]:
        m = quat.shape[0]
        if m == 0:
            return []
        t, gyro, acc = (np.concatenate(parts) for parts in zip(*self._held, strict=True))
        self._held = [(t[m:], gyro[m:], acc[m:])] if m < t.size else []
        return self.odo.push(t[:m], gyro[:m], acc[:m], quat)
