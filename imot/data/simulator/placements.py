"""Where the phone is: its offset from the trunk and its orientation relative to the trunk, over time.

Device pose = reference pose x placement pose: p_dev = p_ref + R_ref * offset(t), q_dev = q_ref * q_rel(t).
The reference is the trunk for every placement but the trolley, whose reference is the smooth path ahead of the
walker (no gait bounce reaches a trolley; wheel vibration does). Device axes follow Android: x right, y up the
screen, z out of the screen.
- handheld: held in front at chest height, screen tilted toward the face;
- swing: in a hand swinging with the arm (a pendulum about the shoulder at half the step rate);
- pocket: front trouser pocket, rotating with the thigh at half the step rate;
- bag: shoulder bag, a pendulum lagging the trunk's motion;
- body: strapped to the chest;
- trolley: lying flat on a pushed trolley, jolted by the pusher's steps; its wheel vibration is OxIOD's, added
  after the pose (:mod:`imot.data.simulator.vibration`, version 6); versions 1-5 shook the pose with tones
  (8-30 Hz and under 0.15 x the sample rate, scaled by the gait intensity, so zero when stopped).
The pendulum terms of swing, pocket and bag are locked to the gait (:data:`_PENDULUM_PHASES`), or, as in the
simulator's version 1, drawn uniformly per recording (``SimConfig.pendulum_phases``).
Each placement has its own slow wobble (a rotation about the device's own origin, so a still walker still reads
exactly g). A placement change mid-recording blends offsets and orientations over two seconds with a C2
smoothstep (quintic), so the motion stays twice differentiable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from imot import rotations
from imot.data.simulator.body import PHASE_SPREAD_RAD, SURGE_SCALE, BodyState, axis_quaternion
from imot.data.simulator.config import check_step_dynamics
from imot.rotations import quaternion_rotvec, rotvec_quaternion

#: Wobble amplitude per axis [deg] and whether the placement hangs from the trunk.
_WOBBLE_DEG = {"handheld": 3.0, "swing": 4.0, "pocket": 2.0, "bag": 5.0, "body": 1.5, "trolley": 0.3}


#: Phases [rad] of the two pendulum terms of :meth:`Placement.relative`, relative to the gait phase theta (0 at
#: mid-stance, pi at heel strike; body.gait_phases), for the placements that hang from the body. The term at the
#: step rate is locked to the gait, as in real walking: at the phone it is as large as the trunk's own fore-aft
#: surge, so its phase decides whether the phone's motion reads as forward or backward. Drawn uniformly (version
#: 1's draw, ``SimConfig.pendulum_phases="uniform"``), it decided which pocket walks a network trained on the
#: other placements walked backwards (docs/results/robustness/README.md, leave one placement out).
#: Locked (the default), the bag also swings as a passive pendulum would (:data:`BAG_LOCKED_DEG`); under the
#: uniform draw its 2-5 degrees stay (locked at those, they reversed the phone's fore-aft motion and a network
#: that never saw a bag walked every bag walk backwards: same section).
#: The term at half the step rate belongs to one side of the body (left or right pocket or hand), a coin toss:
#: that centre is shifted by pi half the time. Centres:
#: - pocket (thigh angle, forward > 0): the first and second harmonics of a typical sagittal hip angle over a
#:   stride (about 25 deg of flexion at heel strike, extension through stance to about -12 deg at 55 % of the
#:   stride, flexion through swing to about 27 deg at 90 %): 3.29 and 0.85 rad;
#: - swing and bag (a hand or a bag hanging from the shoulder): pendulums driven by the trunk's fore-aft surge at
#:   the step rate, above their resonance (g / L < (2 pi cadence)^2), so they swing against the trunk's
#:   displacement (-sin theta): angle +sin theta, phase 0; the bag's lateral term swings against the sway (3 pi / 2).
#: Each is spread uniformly with the gait phases' standard deviation. Which side the phone is on is not tied to
#: the walker's own lead-foot draw (the pocket leg's stance and the trunk's sway toward it are not related).
_PENDULUM_PHASES = {"swing": (0.0, 0.0), "pocket": (3.29, 0.85), "bag": (0.0, 1.5 * np.pi)}
#: The locked bag's fore-aft swing [deg]: a pendulum of L = 0.45 m (resonance 0.74 Hz) driven at the step rate f
#: (1.5-2.2 Hz) by the trunk's surge x_s (6-12 mm) swings by x_s / L * f^2 / (f^2 - f0^2), 1.1-1.3 x_s / L: about
#: 0.9-1.8 degrees, so the bag stays nearly still in space fore and aft (it moves by -f0^2 / (f^2 - f0^2) x_s, a
#: fifth of the surge, against it). The draw over :data:`BAG_DRAWN_DEG` (version 1's range, kept under the
#: uniform phases) is mapped linearly onto this range, so the random draws stay the same. Under step dynamics
#: "oxiod" and "v4" (versions 4 and 5) the surge, and with it the swing, is :data:`body.SURGE_SCALE` times larger.
BAG_LOCKED_DEG = (0.9, 1.8)
BAG_DRAWN_DEG = (2.0, 5.0)
#: Which of the two terms is at half the step rate (the side of the body).
_SIDE_TERM = {"swing": 0, "pocket": 0, "bag": 1}


def pendulum_phases(name: str, draw: np.ndarray) -> np.ndarray:
    """The placement's four phases from four uniform draws in [0, 2 pi): locked to the gait where
    :data:`_PENDULUM_PHASES` says so, else the draws themselves (the trolley's vibration and jolts).

    Made from the same draws as the uniform phases, so every other draw of a recording stays what it was."""
    if name not in _PENDULUM_PHASES:
        return draw
    out = draw.copy()
    spread = PHASE_SPREAD_RAD * np.sqrt(3.0) * (draw[:2] / np.pi - 1.0)  # uniform, that standard deviation
    out[:2] = np.asarray(_PENDULUM_PHASES[name]) + spread
    out[_SIDE_TERM[name]] += np.pi * float(draw[3] < np.pi)  # the side of the body, from an unused draw
    return out


def _frame(x: list[float], y: list[float]) -> np.ndarray:
    """Quaternion of the device frame whose x and y axes are the given body-frame vectors (z = x cross y)."""
    xv = np.asarray(x, dtype=np.float64)
    xv /= np.linalg.norm(xv)
    yv = np.asarray(y, dtype=np.float64)
    yv = yv - xv * (xv @ yv)
    yv /= np.linalg.norm(yv)
    m = np.stack([xv, yv, np.cross(xv, yv)], axis=1)
    return rotations.from_scipy(Rotation.from_matrix(m))[0]


@dataclass
class Placement:
    """One placement with its per-recording draws (base orientation, wobble, pendulum phases)."""

    name: str
    base_q: np.ndarray
    offset: np.ndarray
    wobble_amp: np.ndarray  # (3, 3) rad: axis x component
    wobble_freq: np.ndarray  # (3, 3) Hz
    wobble_phase: np.ndarray  # (3, 3)
    phase: np.ndarray  # (4,) phases of pendulum terms relative to the gait phase
    amp: np.ndarray  # (4,) amplitudes of pendulum / vibration terms
    vib_freq: np.ndarray  # (6,) trolley vibration frequencies [Hz]
    jolt_vertical: float = 0.5  # the trolley's vertical step jolt, as a share of its fore-aft one
    carried: bool = False  # the trunk carries the phone along its centre (see relative and CARRIED)

    @property
    def on_trolley(self) -> bool:
        return self.name == "trolley"

    def wobble(self, t: np.ndarray) -> np.ndarray:
        arg = 2 * np.pi * t[:, None, None] * self.wobble_freq + self.wobble_phase
        rv = (self.wobble_amp * np.sin(arg)).sum(axis=2)
        return rotvec_quaternion(rv)

    def relative(self, t: np.ndarray, body: BodyState, arm_swing: float, thigh_swing: float
                 ) -> tuple[np.ndarray, np.ndarray]:
        """(offset (N, 3) in the reference frame, q_rel (N, 4)) at times ``t``."""
        off, q = self._pose(t, body, arm_swing, thigh_swing)
        if self.carried:  # the offset turns with the trunk's heading only: in the trunk's frame, undo the rest
            off = rotations.rotate(rotations.multiply(rotations.conjugate(body.q), body.q_heading), off)
        return off, q

    def _pose(self, t: np.ndarray, body: BodyState, arm_swing: float, thigh_swing: float
              ) -> tuple[np.ndarray, np.ndarray]:
        """The offset and q_rel of :meth:`relative` as a rigid trunk would carry them."""
        n = t.shape[0]
        g, th = body.gait, body.theta
        wob = self.wobble(t)
        half = th / 2
        if self.name in ("handheld", "body"):
            return np.broadcast_to(self.offset, (n, 3)).copy(), rotations.multiply(self.base_q, wob)
        if self.name in ("swing", "pocket"):
            amp, length = (arm_swing, 0.62) if self.name == "swing" else (thigh_swing, 0.22)
            alpha = g * (amp * np.sin(half + self.phase[0]) + self.amp[0] * np.sin(th + self.phase[1]))
            if self.name == "pocket":
                alpha = alpha + g * self.amp[1]  # the thigh is flexed forward on average while walking
            off = self.offset + length * np.stack([np.sin(alpha), np.zeros(n), -np.cos(alpha)], axis=1)
            q = rotations.multiply(axis_quaternion(1, -alpha), rotations.multiply(self.base_q, wob))
            return off, q
        if self.name == "bag":
            fa = g * self.amp[0] * np.sin(th + self.phase[0])
            lat = g * self.amp[1] * np.sin(half + self.phase[1])
            q_pend = rotations.multiply(axis_quaternion(1, -fa), axis_quaternion(0, lat))
            off = self.offset + rotations.rotate(q_pend, np.array([0.0, 0.0, -0.45]))
            return off, rotations.multiply(q_pend, rotations.multiply(self.base_q, wob))
        # trolley: wheel vibration, vertical and a little tilt, scaled by the gait intensity (0 when stopped)
        vib_arg = 2 * np.pi * t[:, None] * self.vib_freq + self.phase[0] * np.arange(1, 7)
        w = 1.0 / (2 * np.pi * self.vib_freq) ** 2  # position amplitude giving unit acceleration amplitude
        z = g * self.amp[0] * (w * np.sin(vib_arg)).sum(axis=1)
        x = g * self.amp[1] * (w * np.cos(vib_arg + 1.0)).sum(axis=1)
        # the pusher's steps jolt the trolley at the step rate (fore-aft and vertical)
        x = x + g * self.amp[3] * np.sin(th + self.phase[1])
        z = z + g * self.jolt_vertical * self.amp[3] * np.sin(th + self.phase[2])
        off = self.offset + np.stack([x, np.zeros(n), z], axis=1)
        tilt = g[:, None] * self.amp[2] * np.stack([np.sin(vib_arg[:, 0]), np.sin(vib_arg[:, 1]), np.zeros(n)], 1)
        return off, rotations.multiply(self.base_q, rotations.multiply(wob, rotvec_quaternion(tilt)))


#: The placements the trunk carries along its centre and heading, by ``SimConfig.step_dynamics``: the trunk's pitch
#: and roll turn the phone but do not swing it about the centre of mass on a 0.3 m lever.
#: The held phone (version 4 on). Measured on OxIOD's three handheld training walks (realism.step_band): the phone's
#: pitch rate about the axis to the left of the walking direction leads the vertical step-band acceleration by
#: 149-167 degrees, as the simulated trunk's pitch does (155-172 in version 3, 180-200 carried), while its fore-aft
#: acceleration leads the vertical by 77-79 degrees at 0.83-0.96 of its size, which the rigid lever of versions 1-3
#: cancelled (0.1-0.3 of it, the lead anywhere); carried, 0.7-0.9 and 63-112 degrees. (The test walk: 0.74, 78, 167.)
#: The chest-strapped phone (version 5). The lever is no better there: the trunk's pitch in walking is not a rigid
#: rotation about the centre of mass, and the upper body's fore-aft acceleration is an attenuated copy of the lower
#: trunk's at the step frequency (the gait literature's trunk and head accelerometry), not its opposite. On the
#: lever, the 0.8-2 degree pitch moves a phone 0.3 m up by 4-10 mm against an 11-22 mm surge, so for a walker with
#: a small surge and a large pitch the chest's fore-aft step motion lost its lead over the vertical (3 degrees for
#: one of the eight walkers of `imot experiment shift`, 58-114 for the rest, against 70-119 for their held phones)
#: and with it the cue to the direction of the walk; carried, the chest moves as the held phone does (ratio
#: 0.73-1.38, lead 77-101 degrees). The surge was made 1.8 times as large to match a phone held at chest height, so
#: it is already the upper trunk's fore-aft motion; a lever on top counts the trunk's attenuation twice. OxIOD has
#: no chest-strapped phone to check this against; the held phone at chest height is the nearest real measurement.
#: The swinging hand and the bag (version 5) hang from the shoulder, 0.45 m up, carried for the same reason, their
#: pendulums hanging in the carried frame; it changes their step band little (the leads by at most 20 degrees), which
#: their own pendulum motion sets: the arm rises at both ends of its swing (a step-rate vertical term of
#: 0.62 m x A^2 / 4, 9-27 mm for the 14-24 degree swing, against the trunk's 12-22 mm bounce) and its step-rate
#: harmonic moves the hand fore and aft by 22-54 mm (the trunk's surge 11-22), so neither shows the trunk's cue.
CARRIED = {"oxiod": ("handheld", "body", "swing", "bag"), "v6": ("handheld", "body", "swing", "bag"),
           "v5": ("handheld", "body", "swing", "bag"),
           "v4": ("handheld",), "v3": ()}

#: The trolley's step jolts by ``SimConfig.step_dynamics``: (share of version 3's fore-aft size, vertical share of
#: the fore-aft). From version 4 on (step dynamics "oxiod", "v4"): on OxIOD's six trolley training and validation
#: walks the phone's step-band acceleration is 0.042-0.068 m/s^2 RMS fore and aft and 0.009-0.011 vertically (the
#: sensor's floor: the pusher pushes horizontally; the test walk 0.047 and 0.012); version 3's jolts gave 0.07-0.16
#: and 0.03-0.08, these 0.06-0.07 and 0.003 (realism.step_band, benchmarks/sim_vs_real.py).
TROLLEY_JOLT = {"oxiod": (0.45, 0.0), "v6": (0.45, 0.0), "v5": (0.45, 0.0), "v4": (0.45, 0.0), "v3": (1.0, 0.5)}
#: The step dynamics whose trolley vibrates as OxIOD's (:mod:`imot.data.simulator.vibration`, version 6) instead of
#: with versions 1-5's tones in its pose.
MEASURED_VIBRATION = ("oxiod", "v6")
#: The step dynamics whose held phone turns in the hand as OxIOD's (:mod:`imot.data.simulator.hand`, version 7).
MEASURED_HAND = ("oxiod",)


def make_placement(name: str, rng: np.random.Generator, rate_hz: float = 200.0, locked: bool = False,
                   step_dynamics: str = "oxiod") -> Placement:
    """Draw one placement's parameters for a recording (vibration under 0.15 x ``rate_hz``, see sensors);
    ``locked``: the pendulum phases locked to the gait (:func:`pendulum_phases`) instead of uniform;
    ``step_dynamics``: ``SimConfig.step_dynamics`` (which phones are carried, :data:`CARRIED`; the trolley's
    step jolts, :data:`TROLLEY_JOLT`)."""
    check_step_dynamics(step_dynamics)
    u = rng.uniform
    if name == "handheld":
        beta = np.deg2rad(u(20.0, 45.0))
        base = _frame([0.0, -1.0, 0.0], [np.cos(beta), 0.0, np.sin(beta)])
        base = rotations.multiply(axis_quaternion(2, np.deg2rad(u(-10, 10))), base)
        offset = np.array([u(0.25, 0.35), u(-0.1, 0.05), u(0.25, 0.35)])
    elif name == "swing":
        down = np.deg2rad(u(15.0, 45.0))
        base = _frame([np.cos(down), 0.0, np.sin(down)], [np.sin(down), 0.0, -np.cos(down)])
        offset = np.array([0.0, -0.2, 0.45])
    elif name == "pocket":
        flip = rng.choice([-1.0, 1.0])
        base = _frame([0.0, -flip, 0.0], [0.0, 0.0, -flip])  # screen facing forward or back, top up or down
        offset = np.array([0.0, -0.1, 0.0])
    elif name == "bag":
        yaw = u(-np.pi, np.pi)
        base = rotations.multiply(axis_quaternion(2, yaw), _frame([-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]))
        offset = np.array([0.05, -0.22, 0.45])
    elif name == "body":
        base = _frame([0.0, 1.0, 0.0], [0.0, 0.0, 1.0])
        offset = np.array([0.12, 0.0, 0.3])
    elif name == "trolley":
        base = rotations.multiply(axis_quaternion(2, np.deg2rad(u(-8, 8))), _frame([0.0, -1.0, 0.0], [1.0, 0, 0]))
        offset = np.array([0.6, 0.0, 0.0])  # height comes from the trolley reference
    else:
        raise ValueError(f"unknown placement {name!r}")
    amp = np.deg2rad(_WOBBLE_DEG[name]) * u(0.6, 1.2, size=(3, 3)) / np.sqrt(3)
    pend = {
        "swing": [np.deg2rad(u(2, 5)), 0.0, 0.0, 0.0],
        "pocket": [np.deg2rad(u(2, 5)), np.deg2rad(u(5, 12)), 0.0, 0.0],
        "bag": [np.deg2rad(u(*BAG_DRAWN_DEG)), np.deg2rad(u(3, 8)), 0.0, 0.0],
        "trolley": [u(0.3, 0.5), u(0.05, 0.15), np.deg2rad(u(0.1, 0.3)), u(0.0015, 0.003)],
    }.get(name, [0.0, 0.0, 0.0, 0.0])
    if locked and name == "bag":  # the same draw, on a passive pendulum's range (in proportion to the surge)
        (lo, hi), (a, b) = np.deg2rad(BAG_LOCKED_DEG), np.deg2rad(BAG_DRAWN_DEG)
        pend[0] = (lo + (pend[0] - a) / (b - a) * (hi - lo)) * SURGE_SCALE[step_dynamics]
    wobble_freq, wobble_phase = u(0.05, 0.6, size=(3, 3)), u(0, 2 * np.pi, size=(3, 3))
    phases = u(0, 2 * np.pi, size=4)  # drawn whatever ``locked`` says, so no other draw depends on it
    jolt_vertical = 0.5
    if name == "trolley":
        share, jolt_vertical = TROLLEY_JOLT[step_dynamics]
        pend[3] *= share
        if step_dynamics in MEASURED_VIBRATION:  # no tones in the pose (drawn all the same, for the later draws)
            pend[0] = pend[1] = pend[2] = 0.0
    return Placement(
        name=name,
        base_q=base,
        offset=offset,
        wobble_amp=amp,
        wobble_freq=wobble_freq,
        wobble_phase=wobble_phase,
        phase=pendulum_phases(name, phases) if locked else phases,
        amp=np.asarray(pend, dtype=np.float64),
        # wheel vibration: 8-30 Hz, kept well below Nyquist at low rates (0.1-0.15 x rate at 50 Hz)
        vib_freq=u(min(8.0, 0.1 * rate_hz), min(30.0, 0.15 * rate_hz), size=6),
        jolt_vertical=jolt_vertical,
        carried=name in CARRIED[step_dynamics],
    )


def smoothstep5(x: np.ndarray) -> np.ndarray:
    """C2 blend weight 6x^5 - 15x^4 + 10x^3 on [0, 1], clamped outside."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (x * (6 * x - 15) + 10)


def blend_poses(w: np.ndarray, off_a: np.ndarray, q_a: np.ndarray, off_b: np.ndarray, q_b: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Blend two relative poses with weight ``w`` (0 -> a, 1 -> b): offsets linearly, orientations by slerp."""
    rel = quaternion_rotvec(rotations.multiply(rotations.conjugate(q_a), q_b))
    # near 180 degrees the shortest rotation vector can flip to its antipode from one sample to the next; take,
    # per sample, the branch (r or r - 2 pi r/|r|) nearer to the blend's middle value so the blend stays smooth
    mid = rel[int(np.argmin(np.abs(w - 0.5)))]
    ang = np.linalg.norm(rel, axis=1, keepdims=True)
    alt = rel * (ang - 2 * np.pi) / np.maximum(ang, 1e-12)
    use_alt = np.linalg.norm(alt - mid, axis=1) < np.linalg.norm(rel - mid, axis=1)
    rel = np.where(use_alt[:, None], alt, rel)
    q = rotations.multiply(q_a, rotvec_quaternion(w[:, None] * rel))
    return off_a + w[:, None] * (off_b - off_a), q
