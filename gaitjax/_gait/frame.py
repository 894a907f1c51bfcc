"""The walker's lab frame and the floor, and the parts of a walk the cycle statistics leave out.

Every gait quantity is measured in the *lab frame* (docs/design.md, "Gait analysis"): X forward
along the walking direction, Y up from the floor, Z to the walker's right (right-handed; OpenSim's
ground axes), metres, the origin on the floor below the pelvis in the first analysed frame.

- Up: given (``Floor.up``: ``--pitch``, ``--floor-normal`` or a calibration), else estimated:
  perpendicular to the pelvis' travel, towards the mean torso axis (``walker_frame.estimate_up``),
  then tilted along the walking direction by a line fitted to the *stance points* (the lowest
  foot point, or the ankle where there are no feet, at rest on the floor: the median position of
  each run of frames where it moves slower than ``STANCE_SPEED_SHARE`` of the pelvis, over
  ``MIN_STANCE_S`` or more).  The sideways tilt stays the walker's: the two rows of footprints,
  a step width apart, would give it to a few degrees at best.
- The floor's height: from ``Floor.height`` (``--camera-height``) where given; else the median
  height of the stance points, less ``ANKLE_HEIGHT_SHARE`` of the stature (from the legs' length)
  where the stance points are ankles (no feet: the floor is then a plane under the ankles, not
  seen), or nothing where they are foot points.
- Forward per frame (``heading``): the pelvis' horizontal velocity fitted over a stride's window
  (``walker_frame.track_velocity``, ``HALF_WINDOW_S``), the ends turned on at the walk's turn rate
  (``walker_frame.turn_ends``).  The lab X is their mean over the steady frames.
- Trimmed (``steady`` False): turns, where the heading turns faster than ``TURN_RATE_DEG_S``, and
  an entry or an exit, the frames at either end of the walk where the pelvis' speed is under
  ``RAMP_SPEED_SHARE`` of the median.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .._errors import InputError
from .._model.body import FOOT_POINTS, JOINT_INDEX as J
from .._model.floor import Floor
from .._model.geometry import unit
from .._perception.walker_frame import estimate_up, track_velocity, turn_ends, window_half
from .signal import runs, smooth

#: Ankle joint centre's height over the stature (Drillis & Contini 1966: 0.039).
ANKLE_HEIGHT_SHARE = 0.039
#: Thigh + shank over the stature (the prior of ``_perception/lengths.py``).
LEG_SHARE = 0.491
#: A foot point moving slower than this share of the pelvis' median speed is at rest.
STANCE_SPEED_SHARE = 0.35
#: The shortest rest (s) that counts as a stance.
MIN_STANCE_S = 0.1
#: Stance phases needed to estimate the floor.
MIN_STANCES = 2
#: Heading rates (degrees per second) beyond this are a turn.
TURN_RATE_DEG_S = 25.0
#: Speeds under this share of the median speed at the ends of the walk are an entry or an exit.
RAMP_SPEED_SHARE = 0.8
#: Pelvis travel (m) below which there is no walking direction.
MIN_TRAVEL_M = 0.3


@dataclasses.dataclass(frozen=True)
class LabFrame:
    """The lab frame of a walk and what was trimmed from its statistics.

    rotation : float64[3, 3]   rows: lab X (forward), Y (up), Z (right) in the camera frame
    origin : float64[3]        camera-frame point on the floor, the lab origin
    heading : float64[N, 3]    per-frame forward, unit, horizontal (camera frame)
    steady : bool[N]           frames the cycle statistics use
    trimmed : list of dict     ``{"first_frame", "last_frame", "why"}`` (turn, entry, exit)
    up_from, floor_from : str  where up and the floor's height came from, in words
    ankle_height_m : float or None  the ankle's height above the floor assumed (no feet)
    speed : float64[N]         the pelvis' horizontal speed (m/s) per frame
    turn_rate : float64[N]     the heading's rate (degrees per second, positive to the left)
    """

    rotation: np.ndarray
    origin: np.ndarray
    heading: np.ndarray
    steady: np.ndarray
    trimmed: list
    up_from: str
    floor_from: str
    ankle_height_m: float | None
    speed: np.ndarray
    turn_rate: np.ndarray

    @property
    def up(self) -> np.ndarray:
        return self.rotation[1]

    def to_lab(self, points: np.ndarray) -> np.ndarray:
        """Camera-frame points ``[..., 3]`` -> lab frame ``[..., 3]`` (m)."""
        return (np.asarray(points, dtype=np.float64) - self.origin) @ self.rotation.T

    def heading_lab(self) -> np.ndarray:
        """``[N, 3]``: the per-frame forward in lab coordinates (Y = 0)."""
        return self.heading @ self.rotation.T

    def as_dict(self) -> dict:
        return {"axes": "X forward (walking direction), Y up (from the floor), Z right; metres",
                "x_in_camera": [float(v) for v in self.rotation[0]],
                "up_in_camera": [float(v) for v in self.rotation[1]],
                "origin_in_camera": [float(v) for v in self.origin],
                "up_from": self.up_from, "floor_from": self.floor_from,
                "ankle_height_m": self.ankle_height_m, "trimmed": self.trimmed,
                "steady_frames": int(self.steady.sum())}


def _horizontal(v: np.ndarray, up: np.ndarray) -> np.ndarray:
    return v - (v @ up)[..., None] * up


def stance_points(point: np.ndarray, pelvis_speed: float, fps: float) -> list[int]:
    """Frames (one per stance) where ``point [N, 3]`` rests: the middle of each run of frames where
    it moves slower than ``STANCE_SPEED_SHARE`` of ``pelvis_speed`` (m/s), ``MIN_STANCE_S`` long."""
    v = np.linalg.norm(track_velocity(point, max(1, int(round(0.05 * fps)))), axis=-1) * fps
    slow = v < STANCE_SPEED_SHARE * pelvis_speed
    return [(a + b - 1) // 2 for a, b in runs(slow) if b - a >= max(2, int(round(MIN_STANCE_S * fps)))]


def _stature(joints: np.ndarray) -> float:
    leg = [np.linalg.norm(joints[:, J[f"{s}KN"]] - joints[:, J[f"{s}HP"]], axis=-1)
           + np.linalg.norm(joints[:, J[f"{s}AK"]] - joints[:, J[f"{s}KN"]], axis=-1) for s in "RL"]
    return float(np.median(np.concatenate(leg))) / LEG_SHARE


def lab_frame(joints3d: np.ndarray, fps: float, floor: Floor | None = None,
              feet: dict[str, np.ndarray] | None = None) -> LabFrame:
    """The lab frame of a walk ``joints3d [N, 14, 3]`` (camera frame, m, finite) at ``fps``, with the
    floor ``floor`` where known and the foot points ``feet`` (``FOOT_POINTS``) where given.

    Raises InputError (one line) when the walk gives no walking direction or the floor cannot be
    estimated (too few stance phases)."""
    x = np.asarray(joints3d, dtype=np.float64)
    n = x.shape[0]
    pel = x[:, J["PEL"]]
    half = window_half(fps)
    vel = track_velocity(pel, half) * fps                              # m/s
    travel = float(np.linalg.norm(pel[-1] - pel[0]))
    if travel < MIN_TRAVEL_M:
        raise InputError(f"cannot estimate the walking direction and the floor: the pelvis travels {travel:.2f} m "
                         f"over the walk (needs {MIN_TRAVEL_M} m)")
    torso = unit(x[:, J["NCK"]] - pel).mean(0)
    if floor is not None:
        up, up_from = np.asarray(floor.up, dtype=np.float64), "given (--pitch, --floor-normal or a calibration)"
    else:
        up, up_from = estimate_up(vel, torso), "estimated: perpendicular to the pelvis' travel, towards the torso axis"
    if feet is not None and all(k in feet for k in FOOT_POINTS):
        low = {s: np.where((feet[f"{s}HE"] @ up)[:, None] < (feet[f"{s}TO"] @ up)[:, None],
                           feet[f"{s}HE"], feet[f"{s}TO"]) for s in "RL"}       # p . up is the height
        what = "the lowest foot point"
    else:
        low, what = {s: x[:, J[f"{s}AK"]] for s in "RL"}, "the ankle"
    speed = np.linalg.norm(_horizontal(vel, up), axis=-1)
    median_speed = float(np.median(speed))
    pts = np.array([low[s][i] for s in "RL" for i in stance_points(low[s], median_speed, fps)
                    if np.isfinite(low[s][i]).all()]).reshape(-1, 3)
    if len(pts) < MIN_STANCES:
        raise InputError(f"cannot estimate the floor: {what} rests in {len(pts)} stance phase(s) over the walk "
                         f"(needs {MIN_STANCES}); give --pitch (or --floor-normal) and --camera-height")
    fwd0 = unit(_horizontal(vel.mean(0), up))
    if floor is None and len(pts) >= 3 and np.ptp(pts @ fwd0) > 0.5:
        # tilt up along the walking direction by the stance points' slope
        h, s = pts @ up, pts @ fwd0
        slope = np.polyfit(s - s.mean(), h, 1)[0]
        up = unit(up - slope * fwd0)
        up_from += ", tilted along the walk by the stance points' slope"
    heights = pts @ up                                                 # up to a constant, the height
    ankle_h = None
    if floor is not None and floor.height is not None:
        floor_level = -floor.height                                     # the camera centre is at 0
        floor_from = "given (--camera-height or a calibration)"
    elif what == "the ankle":
        ankle_h = round(ANKLE_HEIGHT_SHARE * _stature(x), 4)
        floor_level = float(np.median(heights)) - ankle_h
        floor_from = (f"estimated: {ankle_h:.3f} m ({ANKLE_HEIGHT_SHARE} of the stature from the legs' length) "
                      f"below the ankles' median height at rest over {len(pts)} stance phases (no foot points)")
    else:
        floor_level = float(np.median(heights))
        floor_from = f"estimated: the median height of the lowest foot point over {len(pts)} stance phases"
    heading = turn_ends(unit(_horizontal(vel, up)), up, half)         # the ends turned on at the walk's rate
    speed = np.linalg.norm(_horizontal(vel, up), axis=-1)
    e2 = unit(np.cross(up, fwd0))                                     # camera-frame axis to the walker's left
    ang = np.unwrap(np.arctan2(heading @ e2, heading @ fwd0))
    rate = np.degrees(np.gradient(smooth(ang, max(1, half // 2)))) * fps if n > 2 else np.zeros(n)
    steady, trimmed = _trim(speed, rate)
    if not steady.any():
        raise InputError("cannot analyse the walk: every frame is a turn, an entry or an exit")
    xf = unit(_horizontal(heading[steady].mean(0), up))
    R = np.stack([xf, up, np.cross(xf, up)])
    origin = pel[0] - ((pel[0] @ up) - floor_level) * up
    return LabFrame(R, origin, heading, steady, trimmed, up_from, floor_from, ankle_h, speed, rate)


def _trim(speed: np.ndarray, rate: np.ndarray):
    """``(steady [N], trimmed)``: turns anywhere, slow frames at the ends."""
    n = len(speed)
    why = np.array([""] * n, dtype=object)
    why[np.abs(rate) > TURN_RATE_DEG_S] = "turn"
    slow = speed < RAMP_SPEED_SHARE * np.median(speed)
    for a, b in runs(slow):
        if a == 0:
            why[a:b] = np.where(why[a:b] == "", "entry", why[a:b])
        if b == n:
            why[a:b] = np.where(why[a:b] == "", "exit", why[a:b])
    trimmed = []
    for a, b in runs(why != ""):
        reasons = sorted(set(why[a:b]))
        trimmed.append({"first_frame": a, "last_frame": b - 1, "why": " and ".join(reasons)})
    return why == "", trimmed
