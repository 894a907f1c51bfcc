"""A parametric synthetic walker in the spirit of Cutting (1978), seen by a pinhole camera.

Convention
----------
World frame: X along the walking direction, Y up, Z to the walker's right (metres, right-handed),
ground at Y = 0.  Gait phase p in [0, 1), right heel strike at p = 0.  Joint angles in degrees:
hip flexion is the thigh's forward angle from the vertical, knee flexion bends the shank
backwards, shoulder flexion swings the upper arm forwards, elbow flexion bends the forearm
forwards.  The arm swings opposite to the leg of its side; pelvis and shoulders counter-rotate.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .._errors import InputError
from .._model.body import DEFAULT_HEIGHT_M, JOINT_INDEX, JOINTS, SEGMENT_NAMES, BodyModel, HeadModel
from .._model.camera import Camera
from .._settings import option

#: Named camera azimuths (degrees) around the walker, measured from straight ahead towards
#: the walker's right: ``front`` looks back along the walking direction (the walker
#: approaches along the optical axis, as the paper's IMG1), ``front-right`` stands ahead
#: and to the right (IMG2), ``side`` sees the walker's right side.
VIEWS: dict[str, float] = {"front": 0.0, "front-right": 40.0, "side": 90.0}

# Joint-angle key points over the gait cycle (phase, degrees); smoothed by a Fourier fit.
_HIP = [(0.00, 22), (0.10, 20), (0.30, 4), (0.50, -16), (0.60, -12), (0.75, 8), (0.88, 24)]
_KNEE = [(0.00, 5), (0.15, 18), (0.40, 5), (0.55, 18), (0.70, 60), (0.80, 50), (0.92, 14)]
# Ankle dorsiflexion (the angles' sign): plantarflexion after heel strike, dorsiflexion in stance,
# push-off to toe-off at 62 %, neutral in swing (after Winter's normal walking).
_ANKLE = [(0.00, 0), (0.07, -5), (0.45, 10), (0.62, -15), (0.75, 0), (0.90, 2)]


def _fourier_curve(keys, harmonics: int = 4):
    """Periodic smooth curve through piecewise-linear key points: phase -> degrees."""
    grid = np.linspace(0.0, 1.0, 512, endpoint=False)
    ph = np.array([k[0] for k in keys] + [1.0])
    val = np.array([k[1] for k in keys] + [keys[0][1]], dtype=float)
    samples = np.interp(grid, ph, val)
    coef = np.fft.rfft(samples) / grid.size
    coef[harmonics + 1:] = 0.0

    def curve(p):
        p = np.asarray(p, dtype=float)
        out = np.full(p.shape, coef[0].real)
        for h in range(1, harmonics + 1):
            out += 2.0 * (coef[h].real * np.cos(2 * np.pi * h * p) - coef[h].imag * np.sin(2 * np.pi * h * p))
        return out

    return curve


_hip_curve = _fourier_curve(_HIP)
_knee_curve = _fourier_curve(_KNEE)
_ankle_curve = _fourier_curve(_ANKLE)
_HIP_MEAN = float(np.mean(_hip_curve(np.linspace(0, 1, 256, endpoint=False))))


def _rot_y(angle):
    """Rotations about the world's vertical Y, ``[...] rad -> [..., 3, 3]``."""
    c, s = np.cos(angle), np.sin(angle)
    z, o = np.zeros_like(c), np.ones_like(c)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def _rot_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    z, o = np.zeros_like(c), np.ones_like(c)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def _rot_x(angle):
    c, s = np.cos(angle), np.sin(angle)
    z, o = np.zeros_like(c), np.ones_like(c)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def _sagittal(angle, abduction=0.0):
    """Unit limb direction in a body frame, swung forward by ``angle`` (rad) from straight down."""
    ca = np.cos(abduction)
    return np.stack([np.sin(angle) * ca, -np.cos(angle) * ca, np.full_like(angle, np.sin(abduction))], -1)


#: ``WalkerParams`` fields that scale a segment of ``BodyModel.default``'s tree (both sides).
SCALED_SEGMENTS: dict[str, tuple[str, ...]] = {
    "torso_scale": ("NCK-PEL",), "shoulder_width_scale": ("NCK-RSH", "NCK-LSH"),
    "hip_width_scale": ("PEL-RHP", "PEL-LHP"), "upper_arm_scale": ("RSH-REB", "LSH-LEB"),
    "forearm_scale": ("REB-RWR", "LEB-LWR"), "thigh_scale": ("RHP-RKN", "LHP-LKN"),
    "shank_scale": ("RKN-RAK", "LKN-LAK"),
}


@dataclasses.dataclass(frozen=True)
class WalkerParams:
    """Parameters of the synthetic walker (SI units; cadence in steps per minute; angles in degrees).

    The defaults are the walker of the paper's experiments: ``BodyModel.default(height)`` and one
    carriage.  The rest describe what differs between real walkers (``random_walker`` draws them):

    - proportions: ``*_scale`` multiply the segments of ``SCALED_SEGMENTS`` (the shoulders' and
      hips' half-widths included); ``shoulder_drop`` (m) puts the shoulder line below the neck
      (``BodyModel.from_tree_lengths``).
    - arms, in the torso's frame (which leans and turns with the shoulders): ``arm_out_deg`` and
      ``forearm_out_deg`` tilt the upper arm and the forearm outwards of the sagittal plane;
      the upper arm swings ``arm_swing`` times the hip's swing, opposite to the leg of its side,
      about ``arm_swing_offset_deg`` forwards of the torso's axis (so a walker leaning forwards
      with arms hanging plumb has an offset of about the lean), and leaves the plane by
      ``arm_out_swing`` degrees more per degree of that swing forwards (a swaggering walker's
      arms go out as they swing: Bandai's "masculine" take, 18-39 degrees out over a stride);
      the elbow flexes ``elbow_deg`` on average, plus ``elbow_swing`` times the upper arm's swing
      from its mean.
    - legs, in the pelvis' frame: ``thigh_out_deg`` and ``shank_out_deg`` tilt them outwards (so
      the step width follows: ``step_width``); ``hip_swing_scale`` scales the hip's flexion curve
      (the step length with it), ``knee_scale`` the knee's.
    - torso: ``lean_deg`` forwards (positive: the neck ahead of the pelvis), ``side_lean_deg``
      towards the walker's right; ``pelvis_rotation_deg`` and ``shoulder_rotation_deg`` the
      girdles' counter-rotation amplitudes; ``bob`` and ``sway`` (m) the pelvis' vertical and
      sideways oscillation.
    """

    height: float = option(DEFAULT_HEIGHT_M, "walker's height (m)", flag="--height", check="positive")
    speed: float = option(1.3, "walking speed (m/s)", flag="--speed", check="positive")
    cadence: float = option(110.0, "steps per minute", flag="--cadence", check="positive")
    fps: float = 30.0
    phase0: float = 0.05
    bob: float = 0.02
    sway: float = 0.015
    pelvis_rotation_deg: float = 5.0
    shoulder_rotation_deg: float = 4.0
    lean_deg: float = 2.0
    turn_deg_s: float = option(0.0, "turn rate (degrees per second, positive: to the walker's right): the walk "
                               "curves along a circle of radius speed / rate", flag="--turn", metavar="DEG_S",
                               check="finite")
    side_lean_deg: float = 0.0
    torso_scale: float = 1.0
    shoulder_width_scale: float = 1.0
    hip_width_scale: float = 1.0
    upper_arm_scale: float = 1.0
    forearm_scale: float = 1.0
    thigh_scale: float = 1.0
    shank_scale: float = 1.0
    shoulder_drop: float = 0.0
    arm_out_deg: float = 6.0
    forearm_out_deg: float = 3.0
    arm_swing: float = 0.6
    arm_swing_offset_deg: float = 0.0
    arm_out_swing: float = 0.0
    elbow_deg: float = 28.0
    elbow_swing: float = 0.5
    thigh_out_deg: float = 0.0
    shank_out_deg: float = 0.0
    hip_swing_scale: float = 1.0
    knee_scale: float = 1.0

    def __post_init__(self):
        if not np.isfinite(self.turn_deg_s):
            raise InputError(f"walker: turn_deg_s must be a finite number, got {self.turn_deg_s}")
        for name in ("height", "speed", "cadence", "fps", "hip_swing_scale", "knee_scale", *SCALED_SEGMENTS):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise InputError(f"walker: {name} must be a positive number, got {v}")
        for name, limit in _ANGLE_LIMITS.items():
            v = getattr(self, name)
            if not (np.isfinite(v) and abs(v) <= limit):
                raise InputError(f"walker: {name} must be a number of degrees in [-{limit:g}, {limit:g}], got {v}")
        for name in ("phase0", "bob", "sway", "shoulder_drop", "arm_swing", "elbow_swing", "arm_out_swing"):
            v = getattr(self, name)
            signed = name in ("phase0", "arm_out_swing")
            if not np.isfinite(v) or (not signed and v < 0):
                raise InputError(f"walker: {name} must be a {'finite' if signed else 'non-negative'} "
                                 f"number, got {v}")

    def body(self) -> BodyModel:
        """The walker's true segment lengths: ``BodyModel.default(height)`` with the scales applied."""
        tree = dict(zip(SEGMENT_NAMES[:13], BodyModel.default(self.height).tree_lengths.tolist()))
        for field, names in SCALED_SEGMENTS.items():
            for name in names:
                tree[name] = tree[name] * getattr(self, field)
        if self.shoulder_drop:
            for name in SCALED_SEGMENTS["shoulder_width_scale"]:
                tree[name] = float(np.hypot(tree[name], self.shoulder_drop))
        return BodyModel.from_tree_lengths(tree, shoulder_drop=self.shoulder_drop)

    def head(self) -> HeadModel:
        """The head model scaled to the walker's height."""
        return HeadModel.default(self.height)


#: Largest magnitude (degrees) of each angle field of ``WalkerParams``.
_ANGLE_LIMITS = {"pelvis_rotation_deg": 30.0, "shoulder_rotation_deg": 30.0, "lean_deg": 45.0, "side_lean_deg": 30.0,
                 "arm_out_deg": 60.0, "forearm_out_deg": 60.0, "arm_swing_offset_deg": 60.0, "elbow_deg": 120.0,
                 "thigh_out_deg": 30.0, "shank_out_deg": 30.0}


def step_width(params: WalkerParams) -> float:
    """Lateral distance (m) between the ankle centres with both legs straight under the hips:
    the hip joints' spread plus what the thighs' and shanks' outward tilts add."""
    L = params.body().as_dict()
    half = (L["PEL-RHP"] + L["RHP-RKN"] * np.sin(np.radians(params.thigh_out_deg))
            + L["RKN-RAK"] * np.sin(np.radians(params.shank_out_deg)))
    return float(2.0 * half)


@dataclasses.dataclass(frozen=True)
class SyntheticSequence:
    """A synthetic walk as a camera sees it.

    Attributes
    ----------
    joints3d : float64[frames, 14, 3]   true joints, camera frame (m)
    head3d : float64[frames, P, 3]      true head feature points, camera frame (m)
    joints2d : float64[frames, 14, 2]   observed joint pixels (with noise if asked)
    head2d : float64[frames, P, 2]      observed head-feature pixels
    feet3d : float64[frames, 4, 3]      true heel and big toe per side (``FOOT_POINTS``), camera frame
    feet2d : float64[frames, 4, 2]      their observed pixels (noise drawn after the joints' and head's)
    """

    joints3d: np.ndarray
    head3d: np.ndarray
    joints2d: np.ndarray
    head2d: np.ndarray
    camera: Camera
    body: BodyModel
    head: HeadModel
    fps: float
    view: str
    noise_px: float
    feet3d: np.ndarray | None = None
    feet2d: np.ndarray | None = None


def parse_view(view: str | float) -> tuple[str, float]:
    """A view name or a yaw in degrees -> (name, azimuth in degrees)."""
    if isinstance(view, (int, float)) and not isinstance(view, bool):
        yaw = float(view)
    elif isinstance(view, str) and view in VIEWS:
        return view, VIEWS[view]
    else:
        try:
            yaw = float(view)
        except (TypeError, ValueError):
            raise InputError(f"unknown view {view!r}: use one of {', '.join(VIEWS)} or a yaw angle in degrees") from None
    if not np.isfinite(yaw):
        raise InputError(f"view yaw must be finite, got {yaw}")
    return f"{yaw:g}", yaw


def walk_world(params: WalkerParams, frames: int, body: BodyModel | None = None, head: HeadModel | None = None):
    """Joints ``[frames, 14, 3]`` and head points ``[frames, P, 3]`` in the world frame (m).

    ``body``, ``head``: default ``params.body()``, ``params.head()``.  The shoulders hang
    ``params.shoulder_drop`` below the neck whatever ``body`` says (give a body built with it)."""
    body = params.body() if body is None else body
    head = params.head() if head is None else head
    t = np.arange(frames) / params.fps
    stride_time = 120.0 / params.cadence
    p = (params.phase0 + t / stride_time) % 1.0
    two_pi_p = 2 * np.pi * p
    L = body.as_dict()
    deg = np.pi / 180

    # Thigh angles are centred on the vertical, so in the torso's frame neither thigh is ahead
    # of the other by more than the lean when the legs pass each other (walking rule 1).
    hip_r = (_hip_curve(p) - _HIP_MEAN) * params.hip_swing_scale
    hip_l = (_hip_curve((p + 0.5) % 1) - _HIP_MEAN) * params.hip_swing_scale
    knee_r, knee_l = _knee_curve(p) * params.knee_scale, _knee_curve((p + 0.5) % 1) * params.knee_scale
    # Arms swing opposite to the leg of their side, coupled to it so the rules hold exactly.
    sh_r = -params.arm_swing * hip_r + params.arm_swing_offset_deg
    sh_l = -params.arm_swing * hip_l + params.arm_swing_offset_deg
    # Elbow flexion: its mean, plus elbow_swing per degree of the upper arm's swing forwards from
    # its mean (written so that the default walker's arithmetic, 22 + 0.5 (sh + 12), is unchanged).
    el0, c = params.elbow_deg - 12 * params.elbow_swing, params.elbow_swing
    el_r = el0 + c * (sh_r - params.arm_swing_offset_deg + 12)
    el_l = el0 + c * (sh_l - params.arm_swing_offset_deg + 12)

    a_th, a_sh = params.thigh_out_deg * deg, params.shank_out_deg * deg
    leg_len = L["RHP-RKN"] * np.cos(a_th) + L["RKN-RAK"] * np.cos(a_sh)
    pel = np.stack([
        params.speed * t,
        leg_len * np.cos(8 * params.hip_swing_scale * deg) - params.bob * np.cos(4 * np.pi * p),
        params.sway * np.sin(two_pi_p),
    ], -1)
    R_pel = _rot_y(params.pelvis_rotation_deg * deg * np.cos(two_pi_p))
    R_tor = _rot_z(np.full(frames, -params.lean_deg * deg)) @ _rot_y(
        -params.shoulder_rotation_deg * deg * np.cos(two_pi_p))
    if params.side_lean_deg:
        R_tor = _rot_x(np.full(frames, params.side_lean_deg * deg)) @ R_tor

    def rot(R, v):
        return np.einsum("fij,fj->fi", R, v)

    ez = np.broadcast_to(np.array([0.0, 0.0, 1.0]), (frames, 3))
    ey = np.broadcast_to(np.array([0.0, 1.0, 0.0]), (frames, 3))
    J = np.zeros((frames, len(JOINTS), 3))
    put = lambda name, value: J.__setitem__((slice(None), JOINT_INDEX[name]), value)  # noqa: E731
    get = lambda name: J[:, JOINT_INDEX[name]]  # noqa: E731

    put("PEL", pel)
    put("RHP", pel + L["PEL-RHP"] * rot(R_pel, ez))
    put("LHP", pel - L["PEL-LHP"] * rot(R_pel, ez))
    put("NCK", pel + L["NCK-PEL"] * rot(R_tor, ey))
    if params.shoulder_drop:
        drop = params.shoulder_drop * rot(R_tor, ey)
        put("RSH", get("NCK") - drop + np.sqrt(L["NCK-RSH"] ** 2 - params.shoulder_drop ** 2) * rot(R_tor, ez))
        put("LSH", get("NCK") - drop - np.sqrt(L["NCK-LSH"] ** 2 - params.shoulder_drop ** 2) * rot(R_tor, ez))
    else:
        put("RSH", get("NCK") + L["NCK-RSH"] * rot(R_tor, ez))
        put("LSH", get("NCK") - L["NCK-LSH"] * rot(R_tor, ez))
    fore = params.forearm_out_deg * deg
    for side, hip, knee, sh, el, sgn in (("R", hip_r, knee_r, sh_r, el_r, 1.0), ("L", hip_l, knee_l, sh_l, el_l, -1.0)):
        arm = (params.arm_out_deg + params.arm_out_swing * (sh - params.arm_swing_offset_deg)) * deg
        def limb(a, b, R, angle, out):      # b hangs from a, swung forwards by angle, out of the plane by out
            return get(a) + L[f"{a}-{b}"] * rot(R, _sagittal(angle * deg, sgn * out))

        put(f"{side}KN", limb(f"{side}HP", f"{side}KN", R_pel, hip, a_th))
        put(f"{side}AK", limb(f"{side}KN", f"{side}AK", R_pel, hip - knee, a_sh))
        put(f"{side}EB", limb(f"{side}SH", f"{side}EB", R_tor, sh, arm))
        put(f"{side}WR", limb(f"{side}EB", f"{side}WR", R_tor, sh + el, fore))
    # The head faces the walking direction, nodding slightly with the step.
    R_head = _rot_y(np.zeros(frames)) @ _rot_z(-2 * deg * np.sin(4 * np.pi * p))
    heads = get("NCK")[:, None, :] + np.einsum("fij,pj->fpi", R_head, head.points)
    if params.turn_deg_s:
        J, heads = _turn(J, heads, t, params)
    return J, heads


def walk_feet(params: WalkerParams, joints: np.ndarray, body: BodyModel) -> np.ndarray:
    """``[frames, 4, 3]``: heel and big toe per side (``FOOT_POINTS``) of world-frame ``joints``.

    Each foot is the rigid triangle of ``_feet.postures.PRIOR_SHARE``'s lengths (ankle-heel,
    ankle-toe, heel-toe over the leg), its sole (heel to toe) level when the ankle angle is 0 and
    the shank vertical, in the leg's sagittal plane (spanned by up and the hips' forward), turned
    from the shank by the ankle angle ``_ANKLE`` of the gait phase."""
    from .._feet.fit import template
    from .._feet.postures import PRIOR_SHARE, leg_length
    frames = joints.shape[0]
    t = np.arange(frames) / params.fps
    p = (params.phase0 + t / (120.0 / params.cadence)) % 1.0
    leg = leg_length(body)
    h0, t0 = template({k: v * leg for k, v in PRIOR_SHARE.items()})
    f = (t0 - h0) / np.linalg.norm(t0 - h0)
    n = np.cross([0.0, 0.0, 1.0], f)                       # in the template's plane, across the sole
    n = n if np.dot(h0, n) > 0 else -n                     # towards the sole (away from the ankle)
    local = np.array([[h0 @ f, h0 @ n], [t0 @ f, t0 @ n]])  # (along the sole, below the ankle)
    up = np.array([0.0, 1.0, 0.0])
    right = joints[:, JOINT_INDEX["RHP"]] - joints[:, JOINT_INDEX["LHP"]]
    right = right - right[:, 1:2] * up
    right /= np.linalg.norm(right, axis=-1, keepdims=True)
    forward = np.cross(up, right)
    out = []
    for side, phase in (("R", p), ("L", (p + 0.5) % 1.0)):
        ak, kn = joints[:, JOINT_INDEX[f"{side}AK"]], joints[:, JOINT_INDEX[f"{side}KN"]]
        v = np.stack([np.sum((kn - ak) * forward, -1), (kn - ak) @ up], -1)
        v /= np.linalg.norm(v, axis=-1, keepdims=True)     # the shank upwards, in the sagittal plane
        beta = np.deg2rad(90.0 - _ankle_curve(phase))      # the foot, turned from it towards forward
        fx = v[:, 0] * np.cos(beta) + v[:, 1] * np.sin(beta)
        fy = -v[:, 0] * np.sin(beta) + v[:, 1] * np.cos(beta)
        f3 = fx[:, None] * forward + fy[:, None] * up
        n3 = fy[:, None] * forward - fx[:, None] * up      # f turned a right angle towards the sole
        out += [ak + a * f3 + b * n3 for a, b in local]
    return np.stack(out, 1)


def _turn(J: np.ndarray, heads: np.ndarray, t: np.ndarray, params: WalkerParams):
    """The straight walk (along +x) bent onto a circle: each frame's body turned about the vertical
    by the heading ``turn_deg_s x t`` around its straight-line root, which now travels the arc."""
    theta = np.deg2rad(params.turn_deg_s) * t
    c, s = np.cos(theta), np.sin(theta)
    z, o = np.zeros_like(c), np.ones_like(c)
    R = np.stack([np.stack([c, z, -s], -1), np.stack([z, o, z], -1), np.stack([s, z, c], -1)], -2)   # x -> heading
    w = np.deg2rad(params.turn_deg_s)
    track = params.speed * np.stack([np.sin(theta) / w, z, (1.0 - np.cos(theta)) / w], -1)   # the arc
    straight = np.stack([params.speed * t, z, z], -1)
    move = lambda X: np.einsum("fij,fpj->fpi", R, X - straight[:, None]) + track[:, None]   # noqa: E731
    return move(J), move(heads)


def camera_pose(azimuth_deg: float, target: np.ndarray, distance: float, height: float,
                pitch_deg: float | str = 0.0):
    """World->camera rotation (3x3) and camera centre for a camera at ``azimuth_deg``
    (0 = straight ahead of the walker, 90 = on the walker's right) from ``distance`` metres
    (horizontally) from ``target``, its centre ``height`` metres above the ground, looking
    ``pitch_deg`` below the horizontal (``"aim"``: at ``target``)."""
    a = np.deg2rad(azimuth_deg)
    out = np.array([np.cos(a), 0.0, np.sin(a)])
    centre = np.array([target[0], height, target[2]]) + distance * out
    if isinstance(pitch_deg, str):
        if pitch_deg != "aim":
            raise InputError(f"pitch must be a number of degrees or 'aim', got {pitch_deg!r}")
        pitch_deg = float(np.degrees(np.arctan2(height - target[1], distance)))
    if not np.isfinite(pitch_deg) or abs(pitch_deg) >= 80:
        raise InputError(f"pitch must be a number of degrees in (-80, 80), got {pitch_deg}")
    p = np.deg2rad(pitch_deg)
    z = -np.cos(p) * out + np.sin(p) * np.array([0.0, -1.0, 0.0])
    x = np.cross(np.array([0.0, -1.0, 0.0]), -out)
    y = np.cross(z, x) if p else np.array([0.0, -1.0, 0.0])
    return np.stack([x, y, z]), centre


def observe(camera: Camera, joints: np.ndarray, head: np.ndarray, noise_px: float, seed: int,
            what_joint: str = "joint", what_head: str = "head point") -> tuple[np.ndarray, np.ndarray]:
    """What the camera sees of camera-frame joints ``[F, 14, 3]`` and head points ``[F, P, 3]``:
    their pixels, plus Gaussian noise of std ``noise_px`` (seeded; the joints' draws first)."""
    j2 = camera.project(joints, what_joint)
    h2 = camera.project(head, what_head)
    if noise_px > 0:
        rng = np.random.default_rng(seed)
        j2 = j2 + rng.normal(0.0, noise_px, j2.shape)
        h2 = h2 + rng.normal(0.0, noise_px, h2.shape)
    return j2, h2


def synthetic_walk(
    view: str | float = "front",
    frames: int = 30,
    fps: float = 30.0,
    noise_px: float = 0.0,
    seed: int = 0,
    params: WalkerParams | None = None,
    camera: Camera | None = None,
    distance: float = 5.0,
    camera_height: float = 1.2,
    pitch_deg: float | str = 0.0,
) -> SyntheticSequence:
    """Simulate ``frames`` frames of walking seen from ``view``; see ``VIEWS``.

    The camera looks at the walker's mid-sequence position from ``distance`` metres (more if
    needed to keep the whole walk at least 2.5 m in front of it).  Gaussian pixel noise of
    standard deviation ``noise_px`` (seeded by ``seed``) is added to the 2-D points only.
    """
    if int(frames) != frames or frames < 3:
        raise InputError(f"frames must be an integer >= 3, got {frames}")
    if not np.isfinite(noise_px) or noise_px < 0:
        raise InputError(f"noise_px must be a non-negative number, got {noise_px}")
    name, yaw = parse_view(view)
    params = dataclasses.replace(params or WalkerParams(), fps=fps)
    body, head = params.body(), params.head()
    camera = camera or Camera()
    joints_w, head_w = walk_world(params, int(frames), body, head)
    mid = 0.5 * (joints_w[0, JOINT_INDEX["PEL"]] + joints_w[-1, JOINT_INDEX["PEL"]])
    half_path = 0.5 * np.linalg.norm(joints_w[-1, JOINT_INDEX["PEL"]] - joints_w[0, JOINT_INDEX["PEL"]])
    distance = max(distance, half_path + 2.5)
    Rc, centre = camera_pose(yaw, mid, distance, camera_height, pitch_deg)
    joints_c = (joints_w - centre) @ Rc.T
    head_c = (head_w - centre) @ Rc.T
    feet_c = (walk_feet(params, joints_w, body) - centre) @ Rc.T
    j2, h2 = observe(camera, joints_c, head_c, noise_px, seed, "walker joint", "walker head point")
    f2 = camera.project(feet_c, "walker foot point")
    if noise_px > 0:
        f2 = f2 + np.random.default_rng([seed, 4]).normal(0.0, noise_px, f2.shape)
    return SyntheticSequence(joints_c, head_c, j2, h2, camera, body, head, float(fps), name, float(noise_px),
                             feet_c, f2)
