"""The whole gait analysis of a reconstruction: lab frame, events, steps, angles, cycles.

``analyse_gait(joints3d, fps, floor, feet)`` runs ``frame.lab_frame``, ``events.detect_events``,
``parameters.steps`` and ``angles.joint_angles`` over the longest run of reconstructed frames and
returns a ``Gait``; docs/design.md, "Gait analysis", has every definition.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .._errors import InputError
from .._model.floor import Floor
from .angles import NAMES, joint_angles, leg_swaps, normalise_cycle
from .events import Event, detect_events, order_violations
from .frame import FOOT_POINTS, LabFrame, lab_frame
from .parameters import DEFINITIONS, SYMMETRY_DEFINITION, steps, summary
from .signal import runs

#: The shortest run of frames analysed (s).
MIN_WALK_S = 0.5
#: Gait cycles longer than this (s) are not a walk's.
MAX_CYCLE_S = 2.5


@dataclasses.dataclass(frozen=True)
class Gait:
    """A walk's gait analysis.  Frames are the analysed run's, ``first`` to ``end`` (exclusive) of the
    input; times in s from the input's frame 0.

    joints_lab : float64[n, 14, 3]      lab frame (``frame``), m
    feet_lab : dict or None             ``FOOT_POINTS`` in the lab frame, or None (no feet)
    events : list of Event              in time order (frames relative to ``first``)
    violations : list of dict           ``order_violations``
    steps : list of dict                ``parameters.steps``
    summary : dict                      ``parameters.summary``
    angles : dict                       name -> float64[n] degrees (``angles.NAMES``, present ones)
    cycles : dict                       name -> float64[K, 101] over the steady cycles of its side
    cycle_frames : dict                 "R"/"L" -> [(start, end)] fractional frames of those cycles
    leg_swaps : bool[N]                 suspected leg swaps per input frame
    events_from : str                   "heels" (the feet's) or "ankles"
    """

    fps: float
    first: int
    end: int
    frame: LabFrame
    joints_lab: np.ndarray
    feet_lab: dict | None
    events: list
    violations: list
    steps: list
    summary: dict
    angles: dict
    cycles: dict
    cycle_frames: dict
    leg_swaps: np.ndarray
    notes: list
    events_from: str = "ankles"

    @property
    def absent(self) -> list[str]:
        """Angle names that could not be measured (the ankles without feet)."""
        return [k for k in NAMES if k not in self.angles]

    def as_dict(self) -> dict:
        """``result.json``'s ``gait``."""
        def curve(v):
            return {"mean": [round(float(x), 3) for x in v.mean(0)],
                    "sd": [round(float(x), 3) for x in v.std(0, ddof=1 if len(v) > 1 else 0)], "cycles": int(len(v))}
        clean = [{k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in r.items()}
                 for r in self.steps]
        lab = self.frame.as_dict()
        lab["trimmed"] = [dict(t, first_frame=t["first_frame"] + self.first, last_frame=t["last_frame"] + self.first)
                          for t in lab["trimmed"]]
        return {"frames_analysed": [self.first, self.end - 1], "lab_frame": lab,
                "events": [dict(e.as_dict(), time_s=round((e.frame + self.first) / self.fps, 5),
                                frame=round(e.frame + self.first, 3)) for e in self.events],
                "order_violations": self.violations, "steps": clean,
                "parameters": self.summary, "definitions": {k: {"unit": u, "definition": d}
                                                             for k, (u, d) in DEFINITIONS.items()},
                "symmetry_index": SYMMETRY_DEFINITION,
                "angles_absent": {k: "no foot points" for k in self.absent},
                "cycles": {k: curve(v) for k, v in self.cycles.items() if len(v)},
                "leg_swap_frames": [int(i) for i in np.flatnonzero(self.leg_swaps)],
                "events_from": self.events_from, "notes": self.notes}


def longest_run(joints3d: np.ndarray) -> tuple[int, int]:
    """``(first, end)`` of the longest run of frames with all 14 joints finite."""
    ok = np.isfinite(joints3d).all((1, 2))
    spans = runs(ok)
    if not spans:
        raise InputError("no reconstructed frame to analyse (every frame has a missing joint)")
    return max(spans, key=lambda ab: ab[1] - ab[0])


def analyse_gait(joints3d: np.ndarray, fps: float, floor: Floor | None = None,
                 feet: dict[str, np.ndarray] | None = None, swaps: np.ndarray | None = None,
                 feet_in_events: bool = False) -> Gait:
    """The gait analysis of ``joints3d [N, 14, 3]`` (camera frame, m; NaN rows where not
    reconstructed) at ``fps``; ``floor`` where known; ``feet``: ``FOOT_POINTS`` -> ``[N, 3]`` camera
    frame, or None; ``swaps``: suspected leg swaps per frame of the input (default: from
    ``joints3d``).  The feet give the ankle angles and the exported foot markers; the floor, the
    events and the step lengths come from them too only with ``feet_in_events`` (otherwise from
    the ankles: reconstructed feet are noisier than the ankles they hang from, and on the CMU
    walks at 2 px heel events put the step length 1.97 -> 3.25 cm and the cadence 0.66 -> 1.28
    steps/min off, docs/design.md "Feet").

    Raises InputError (one line) for a walk too short for one gait cycle, or whose walking
    direction or floor cannot be estimated."""
    x = np.asarray(joints3d, dtype=np.float64)
    first, end = longest_run(x)
    notes = []
    if (first, end) != (0, x.shape[0]):
        notes.append(f"frames {first}-{end - 1} analysed: the longest run of reconstructed frames")
    if (end - first) / fps < MIN_WALK_S:
        raise InputError(f"walk too short for one gait cycle: {end - first} frames ({(end - first) / fps:.2f} s) "
                         "of reconstruction")
    xs = x[first:end]
    fs = None
    if feet is not None:
        missing = [k for k in FOOT_POINTS if k not in feet]
        if missing:
            raise InputError(f"feet: no {', '.join(missing)} (give all of {', '.join(FOOT_POINTS)})")
        fs = {k: np.asarray(v, dtype=np.float64)[first:end] for k, v in feet.items()}
    fe = fs if feet_in_events else None
    lab = lab_frame(xs, fps, floor, fe)
    events = detect_events(xs, fps, lab, fe)
    violations = order_violations(events)
    jl = lab.to_lab(xs)
    fl = None if fs is None else {k: lab.to_lab(v) for k, v in fs.items()}
    rows = steps(jl, fps, lab, events, violations, fl if feet_in_events else None)
    for r in rows:
        r["start_s"] += first / fps
        r["end_s"] += first / fps
    ang = joint_angles(jl, lab.heading_lab(), fl)
    frames = _cycles(events, lab, fps, violations)
    if not (frames["R"] or frames["L"]):
        hs = {s: sum(e.kind == "HS" and lab.steady[int(round(e.frame))] for e in events if e.foot == s) for s in "RL"}
        raise InputError(f"walk too short for one gait cycle: {hs['R']} heel strike(s) of the right foot and "
                         f"{hs['L']} of the left in the {int(lab.steady.sum())} steady frames "
                         "(a cycle runs from one heel strike to the same foot's next)")
    curves = {k: np.array([normalise_cycle(v, a, b) for a, b in frames[k[-1].upper()]]).reshape(-1, 101)
              for k, v in ang.items() if k.endswith(("_r", "_l"))}
    # a cycle with a frame the angle lacks (a foot point missed: the ankle's) is left out of its curve
    curves = {k: c[np.isfinite(c).all(1)] for k, c in curves.items()}
    for k in ("pelvis_tilt", "pelvis_list", "pelvis_rotation"):
        curves[k] = np.array([normalise_cycle(ang[k], a, b) for a, b in frames["R"]]).reshape(-1, 101)
    if fs is None:
        notes.append("no foot points: the ankle stands for the heel and the toe (events, step lengths); the ankle "
                     "angles are absent")
    elif not feet_in_events:
        notes.append("the events, the floor and the step lengths come from the ankles; the feet give the ankle "
                     "angles")
    if violations:
        notes.append(f"{len(violations)} gait event(s) out of order (HS R, TO L, HS L, TO R expected)")
    sw = leg_swaps(x) if swaps is None else np.asarray(swaps, dtype=bool)
    return Gait(fps, first, end, lab, jl, fl, events, violations, rows, summary(rows), ang, curves, frames, sw, notes,
                "ankles" if fe is None else "heels")


def _cycles(events: list[Event], lab: LabFrame, fps: float, violations: list[dict]):
    """Steady cycles per foot: consecutive HS of one foot, every frame between steady, no order
    violation inside, under ``MAX_CYCLE_S``."""
    bad = [v["time_s"] for v in violations]
    frames = {"R": [], "L": []}
    for s in "RL":
        hs = [e for e in events if e.kind == "HS" and e.foot == s]
        for a, b in zip(hs, hs[1:]):
            lo, hi = int(np.floor(a.frame)), int(np.ceil(b.frame))
            if (b.time_s - a.time_s) > MAX_CYCLE_S or not lab.steady[lo:hi + 1].all():
                continue
            if any(a.time_s < t <= b.time_s for t in bad):
                continue
            frames[s].append((a.frame, b.frame))
    return frames
