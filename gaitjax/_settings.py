"""The settings of a run: one tree of frozen dataclasses.

``Settings`` holds ``CandidateSettings`` (what the interpretation tree keeps and where the root
is), ``SearchSettings`` (the transitions of the biframe graph and how it is searched),
``RuleSettings`` (walking rules 3-5 choosing among the revised A*'s paths) and
``RefineSettings`` (the continuous refinement).  ``interpret`` reads the first two, rules 3-5
the third, ``refine`` the fourth.  ``Settings(solver="dp", k=5)`` takes the fields of the first
two groups as flat keywords too, as before the tree.

A field the command line exposes says so in its metadata (``option``): help text, flag, the
scale from the library's unit to the flag's (metres -> mm: 1000) and the check of the flag's
value.  ``gaitjax.cli._options`` builds the flags from it, so each default is written once,
here.  Options that are enumerations are ``Literal`` types, checked in ``__post_init__``.
"""

import dataclasses
import functools
import math
import typing
from typing import Literal

import numpy as np

from ._errors import InputError
from ._model.joint_limits import JointLimits
from ._model.walker_priors import WalkerPriors

Solver = Literal["dp", "astar", "both"]
DPMethod = Literal["auto", "full", "bounded"]
Transitions = Literal["k", "fr"]
Root = Literal["torso", "pnp"]
WalkingRules = Literal["both", "filter", "penalty", "off", "real", "walker"]
Traits = Literal["fixed", "population", "walker"]
DetectorFormat = Literal["anatomical", "openpose", "coco", "mediapipe"]
Girdles = Literal["fit", "hold"]

#: Candidates per frame from which ``SearchSettings(dp="auto")`` uses the branch-and-bound DP,
#: chosen per window of frames (``_search.windowed``).  On CMU 07_03 front-right at 2 px (60
#: frames, 2-440 candidates a frame, windows of 32) the DP took 1.9 s bounded from 64 against
#: 7.0 s bounded from 256, whose windows of up to 255 candidates ran the full DP; at M = 768
#: (front view) the bounded search is about 10x faster (benchmarks/RESULTS.md).
BOUNDED_FROM = 64

#: The median candidates per frame from which ``SearchSettings(prune=True)`` prunes the bounded
#: DP by the cost to go (``_search.cost_to_go``).  Measured side by side on CMU walks, 60 frames
#: (benchmarks/RESULTS.md, "Pruning by the cost to go"): noise-free, median 128-384, the DP ran
#: 2.1-6.3x faster pruned; at 2 px, median 25, its bound is looser (0.89 of the optimum) and
#: computing it cost more than it saved (0.90x).
PRUNE_FROM = 64

#: Where the DP builds the graph a window at a time (``reconstruct``) and a recording's windows do
#: not all fit ``windowed.GRAPH_BUDGET``, the bound's two passes build each window again: it
#: prunes then only from this median (the last window's).  On CMU 07_03, 60 frames, the two
#: builds more cost about 2.2 s front-right (median 181), as much as the pruning saves there (DP
#: 3.0 s against 1.1 s with its bound); seen head-on (median 384) they cost 3.8 s and save 20 s.
PRUNE_REBUILT_FROM = 256


def option(default, help: str, *, flag: str | None = None, scale: float | None = None,
           check: str | None = None, metavar: str | None = None, negate: bool = False):
    """A settings field with what the command line needs to expose it.

    flag : the command-line flag (None: not exposed);  scale : flag value = library value x
    scale (e.g. 1000 for metres shown as mm);  check : the flag's value check, ``"positive"``,
    ``"nonneg"``, ``"int>=1"`` or ``"int>=3"``;  negate : a boolean flag that sets the field to False (its
    command-line default is True).
    """
    return dataclasses.field(default=default, metadata=dict(
        help=help, flag=flag, scale=scale, check=check, metavar=metavar, negate=negate))


@functools.cache
def _hints(cls) -> dict:
    return typing.get_type_hints(cls)


def choices(cls, name: str) -> tuple | None:
    """The values of a ``Literal`` field of a settings class (None for other fields)."""
    hint = _hints(cls).get(name)
    return typing.get_args(hint) if typing.get_origin(hint) is Literal else None


def _either(values) -> str:
    quoted = [repr(v) for v in values]
    return ", ".join(quoted[:-1]) + " or " + quoted[-1]


def _check_choices(obj) -> None:
    for f in dataclasses.fields(obj):
        allowed = choices(type(obj), f.name)
        value = getattr(obj, f.name)
        if allowed is not None and value not in allowed:
            raise InputError(f"{f.name} must be {_either(allowed)}, got {value!r}")


def check_number(name: str, value, *, positive: bool = False, what: str = "a {} number") -> float:
    """``value`` as a float >= 0 (> 0 with ``positive``), else InputError naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(v) or v < 0 or (positive and v == 0):
        raise InputError(f"{name} must be {what.format('positive' if positive else 'non-negative')}, got {value}")
    return v


def _is_int(v) -> bool:
    """An integer value (an int, or a float without a fraction), not a bool."""
    if isinstance(v, (bool, np.bool_)):
        return False
    try:
        return math.isfinite(v) and int(v) == v
    except (TypeError, ValueError):
        return False


def check_limits(n, delta):
    """Validate the revised A*'s ``n`` (int >= 1 or None) and ``delta`` (finite >= 0 or None);
    one must be given.  Returns them as (int, float)."""
    if n is None and delta is None:
        raise InputError("give the number of paths n, the cost margin delta, or both")
    if n is not None:
        if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or n < 1:
            raise InputError(f"n (number of paths) must be an integer >= 1, got {n!r}")
        n = int(n)
    if delta is not None:
        try:
            delta = float(delta)
        except (TypeError, ValueError):
            raise InputError(f"delta (cost margin) must be a number >= 0, got {delta!r}") from None
        if not math.isfinite(delta) or delta < 0:
            raise InputError(f"delta (cost margin) must be a finite number >= 0, got {delta!r}")
    return n, delta


@dataclasses.dataclass(frozen=True)
class CandidateSettings:
    """What the interpretation tree keeps, and where its root is.

    merge_below : FR distance (m) under which two depths merge into one D candidate
    walking_rules : how ``default_knowledge`` applies the walking rules (``rules`` there)
    knowledge : the pruning knowledge, in order; None for ``default_knowledge(rules=walking_rules)``
    strict : a frame that a hard filter would empty is an error (NoCandidateError); otherwise
        that filter keeps the frame's least-violating postures and reports it as relaxed
    chunk : frames enumerated at once (memory: 8192 postures a frame; the candidate stage of
        32 frames peaked at 89 MB with 8, 178 MB with 16, at the same speed)
    root : "torso" slides the head pose's neck along its ray to fit the rigid torso (see
        ``torso_consistent_root``), "pnp" takes the head pose's neck as it is; either way, where
        the head is not seen the root is the torso's, or interpolated (``root.root_track``)
    traits : where the walker-frame knowledge (``walking_rules="walker"``) is centred: "fixed"
        (``RefineSettings.priors`` as given), "population" (the means and spreads of 15 measured
        walkers, ``traits.population_priors``) or "walker" (a first pass under the population's,
        then the walker's own means read off its answer, ``traits.estimate_traits``, and a second
        pass held to them)
    first_pass_s : the seconds of the recording the first pass of ``traits="walker"`` (and
        ``--height``'s lengths pass) sees: its middle ones at about 30 fps
        (``_passes.first_pass_frames``); 0: every frame at the recording's own rate
    trait_rounds : with ``traits="walker"``, how many refinements of the first pass's frames
        settle the walker's traits before the second pass (``_walker_traits.settle_traits``: each
        under the traits read off the last answer, then extrapolated); 0 (the default): the
        traits of the first answer as they are.  Off by default: a detector's conventions bias
        the means it settles on (docs/design.md, "Knowledge that generalises")
    """

    merge_below: float = option(0.01, "merge the two depths of a joint closer than this into one D candidate",
                                flag="--merge-mm", scale=1000.0, check="nonneg")
    walking_rules: WalkingRules = option(
        "both", "walking rules as hard filters, unary penalties, both, or off; 'real': penalties measured to "
        "hold on real captured walking; 'walker': 'real' plus the knowledge in the walker's own frame (limbs in "
        "the sagittal plane, upright torso, square girdles), the same from every camera angle", flag="--rules")
    knowledge: tuple | None = None
    strict: bool = option(False, "a frame that a hard filter would empty is an error (default: keep its "
                          "least-violating postures and report the frame under relaxed_frames)",
                          flag="--strict-filters")
    chunk: int = 8
    root: Root = option("torso", "neck position: the head pose's slid along its ray to fit the rigid torso "
                        "(torso), or the head pose's as it is (pnp); where the head is not seen, the rigid "
                        "torso's, else interpolated", flag="--root")
    traits: Traits = option("fixed", "where the walker-frame knowledge is centred: the priors as given (fixed), "
                            "the means of 15 measured walkers with their spread (population), or the walker's own "
                            "means, read off a first pass under the population's (walker: two passes)",
                            flag="--traits")
    first_pass_s: float = option(4.0, "seconds of the recording the walker's first pass sees (the middle ones, "
                                 "at about 30 fps; also --height's lengths pass): a long recording then pays one "
                                 "pass a frame; 0: every frame", flag="--first-pass-s", check="nonneg",
                                 metavar="S")
    trait_rounds: int = option(0, "with --traits walker: refinements of the first pass's frames that settle the "
                               "walker's own means (each under the means read off the last answer, then "
                               "extrapolated), so that a lean or an arm's hang the images say little of is not "
                               "pulled to the ordinary walker's; 0: the first answer's means as they are. "
                               "Experimental: 2 helps where the points are the joint centres with noise, and made "
                               "a detector's points worse, whose conventions bias the means it settles on "
                               "(RESULTS.md in the source repository)",
                               flag="--trait-rounds", check="int>=0", metavar="N")

    def __post_init__(self):
        check_number("merge_below", self.merge_below, what="a {} number of metres")
        check_number("first_pass_s", self.first_pass_s, what="a {} number of seconds")
        if not _is_int(self.trait_rounds) or self.trait_rounds < 0:
            raise InputError(f"trait_rounds must be a whole number >= 0, got {self.trait_rounds!r}")
        _check_choices(self)


@dataclasses.dataclass(frozen=True)
class SearchSettings:
    """The biframe graph's transitions and how it is searched.

    transitions : "k" (``k_nearest`` with ``k``) or "fr" (``fr_rule`` with ``fr_threshold``, m)
    k : transitions per candidate (paper IV-A), None for all
    solver : "dp" (exact; the default), "astar" (the paper's), or "both" (the A* cross-checked
        against the DP)
    dp : how the exact DP enumerates: "full" (every triple), "bounded" (branch and bound on the
        limb-wise lower bound, same optimum), or "auto" (bounded from ``BOUNDED_FROM``
        candidates a frame on)
    paths, delta : with either, the revised A* (paper V-A) adds the ``paths`` cheapest paths
        and/or every path within ``delta`` of the optimum, in cost order
    stance_weight : a transition's cost per metre moved by the ankle that moves less (the stance
        foot's): on level ground one foot stays put, so a leg mirrored in depth, whose ankle would
        slide at twice the walking speed, pays (``stance_cost``)
    prune : drop, in the bounded DP, the biframe nodes that a lower bound on their cost to the end
        (``_search.cost_to_go``) proves off every optimal path, where the median candidate count
        reaches ``PRUNE_FROM``; the optimum and its path are the same.  Where the DP builds the
        graph a window at a time (``interpret(keep_graph=False)``, as ``reconstruct`` runs), the
        bound is too (``cost_to_go.windowed_cost_to_go``), and the median is its last window's
    window : frames per window of the exact DP (``_search.windowed``): each window is padded to
        its own candidate count, and the DP's state is carried across, so the optimum is the
        whole sequence's whatever the window
    """

    transitions: Transitions = option("k", "transition rule: k nearest (see --k) or the paper's FR-distance "
                                      "rule (V-A; --k is then ignored)", flag="--transitions")
    k: int | None = option(None, "transitions per candidate: the k with the smallest angular displacement "
                             "(paper IV-A); default: all", flag="--k", check="int>=1")
    fr_threshold: float = option(0.1, "FR rule: a joint whose FR distance exceeds this keeps its F/R label",
                                 flag="--fr-threshold-mm", scale=1000.0, check="positive")
    solver: Solver = option("dp", "exact DP (dp); the paper's A* on the same graph (astar); or both, the A* "
                            "cross-checked against the DP (opt-in: on real walks the A* costs 0.5-3.7x the "
                            "DP noise-free, 4.7x at 2 px)", flag="--solver")
    dp: DPMethod = option("auto", "how the exact DP runs: every triple (full), branch and bound on the "
                          "limb-wise lower bound (bounded: same optimum, much faster with hundreds of "
                          f"candidates a frame), or bounded from {BOUNDED_FROM} candidates a frame on (auto)",
                          flag="--dp")
    paths: int | None = option(None, "also run the revised A*: the N cheapest paths, scored by walking "
                                 "rules 3-5", flag="--paths", check="int>=1", metavar="N")
    delta: float | None = option(None, "revised A*: every path within D of the optimum (with --paths: at "
                                   "most N)", flag="--delta", check="nonneg", metavar="D")
    stance_weight: float = option(0.0, "cost per metre that the slower ankle moves between frames (the stance "
                                  "foot stays on the floor; 0: off)", flag="--stance-weight", check="nonneg",
                                  metavar="W")
    prune: bool = option(True, "do not prune the bounded DP by the cost to go (the same optimum, slower; "
                         "for comparison)", flag="--no-prune", negate=True)
    window: int = option(32, "frames per window of the exact DP (each padded to its own candidate count; "
                         "the DP's state is carried across windows, so the optimum does not depend on it)",
                         flag="--dp-window", check="int>=3", metavar="FRAMES")

    def __post_init__(self):
        _check_choices(self)
        if not _is_int(self.window) or self.window < 3:
            raise InputError(f"window must be a whole number of frames, at least 3, got {self.window!r}")
        thr = self.fr_threshold
        if isinstance(thr, bool) or not isinstance(thr, (int, float)) or not np.isfinite(thr) or thr <= 0:
            raise InputError(f"fr_threshold must be a positive number of metres, got {thr!r}")
        if self.paths is not None or self.delta is not None:
            check_limits(self.paths, self.delta)

    @property
    def revised(self) -> bool:
        """Whether the revised A* runs (``paths`` or ``delta`` given)."""
        return self.paths is not None or self.delta is not None


@dataclasses.dataclass(frozen=True)
class RuleSettings:
    """Tolerances of rules 3-5: a path passes a rule when its score is at most the tolerance.

    rule3_tol (deg/frame), rule4_tol (mm), rule5_tol (deg): pass tolerances of the scores;
    knee_tol: a knee flexed less than this (deg) counts as straight for rule 5;
    clear_deg: a knee flexed more than this (deg) is "clearly flexed";
    vertical_tol: the other leg then counts as vertical within this angle (deg);
    still_deg: rule 3 ignores a step in which either segment swings less than this (deg/frame).

    The defaults hold the synthetic walker's true gait (9-36 frames) with a margin of >= 1.5x.
    """

    rule3_tol: float = 1.0
    rule4_tol: float = 12.0
    rule5_tol: float = 3.0
    knee_tol: float = 25.0
    clear_deg: float = 40.0
    vertical_tol: float = 20.0
    still_deg: float = 0.25

    def __post_init__(self):
        for name in ("rule3_tol", "rule4_tol", "rule5_tol"):       # the excess is divided by them
            object.__setattr__(self, name, check_number(name, getattr(self, name), positive=True))
        for name in ("knee_tol", "clear_deg", "vertical_tol", "still_deg"):
            object.__setattr__(self, name, check_number(name, getattr(self, name)))


@dataclasses.dataclass(frozen=True)
class RefineSettings:
    """Settings of the continuous refinement, a MAP estimate over the sequence (``refine``).

    enabled : run it (``interpret`` does, after the search)
    pixel_sigma : the 2-D points' noise (px); None estimates it from the tracks (``pixel_noise``)
    noise_floor : the least noise an estimate may give, as a share of the person's image height
        (``tracks.noise_floor_px``): real detectors err by about 1 % and often smooth their
        tracks, which fools the estimate; 0: no floor.  Not used with pixel_sigma
    huber : residuals beyond this many sigmas count linearly (robust to outliers)
    bone_sigma, neck_pelvis_sigma, shoulder_sigma : length tolerances (m) of the 13 bones and the
        pelvis width, of NCK-PEL (real spines change it by 2-3 mm) and of RSH-LSH (a girdle)
    accel_scale : multiplies the per-joint acceleration tolerances (``refine.ACCEL_SIGMA``);
        speed_scaled : and so does the walking speed over 1.1 m/s (clipped to 0.8-2)
    knowledge : the walker-frame knowledge (``walker_priors``) in the fit; priors : its tolerances
    floor, floor_sigma : hold the lower ankle's height along up to its median over the window,
        within floor_sigma (m; widened with the knowledge): the floor under the stance foot
    temper_px : the knowledge's tolerances are widened by max(1, temper_px / sigma), so that on
        precise 2-D points the points win
    head : fit the head's feature points too (their pose turns with the fit)
    rounds : walker-frame re-estimations;  max_steps : Levenberg-Marquardt steps per round and
        window;  window, overlap : frames per window of long sequences and frames shared
    strict : a solve that stops without converging is an error (``RefineError``)
    tol : optimistix's relative and absolute tolerance
    limits, joint_limits, limit_sigma_deg : hold knees, elbows and hips inside their ranges of
        motion (``_model.joint_limits``); an angle beyond its range costs its excess in units of
        limit_sigma_deg (degrees), an angle inside costs nothing
    fit_lengths : estimate the segment lengths over the sequence (``segment_fit``: one change per
        group, left and right together), the given lengths a prior within girdle_tol (m: shoulder
        width, hip width, neck-shoulder, pelvis-hip), torso_tol (neck-pelvis) and limb_tol (upper
        arm, forearm, thigh, shank), their sum neck-pelvis + thigh + shank (the walker's size, which
        one camera does not see) within stature_tol; off: every frame held to the given lengths
    girdles : "hold": every frame held to the given girdles; "fit": the girdles the points show
        (shoulder width, hip width, neck-shoulder, pelvis-hip) are unknowns of the fit, one set for the sequence, within girdle_tol of the
        given ones (``segment_fit.GIRDLES``), and the answer's shoulders and hips are moved back
        along their axes to the given widths (``segment_fit.anatomical``): a detector's hip and
        shoulder points are not the joint centres, and a rigid torso held to the given widths
        tilts to fit them.  Off by default: on a real detector's error the fitted widths wander
        (docs/design.md).  fit_lengths fits them with the rest and moves nothing back
    length_bound : with fit_lengths, no group's change leaves the prior's mean by more than this
        many of its tolerances (a stiff hinge: ``refine_problem.bound_excess``)
    detector_format : whose joints the 2-D points are; the prior's mean is the given (anatomical)
        lengths plus that format's typical offsets (``_model.detector_offsets``); "anatomical":
        none.  Only with fit_lengths
    """

    enabled: bool = option(True, "skip the continuous refinement; output the discrete path", flag="--no-refine",
                           negate=True)
    pixel_sigma: float | None = option(None, "noise of the 2-D points (px) weighting the refinement's "
                                       "reprojection; default: estimated from the tracks", flag="--pixel-sigma",
                                       check="positive", metavar="PX")
    noise_floor: float = option(0.0, "the least pixel noise the refinement assumes, in per cent of the person's "
                                "image height (real detectors do not beat about 1; their smoothed tracks fool the "
                                "estimate); 0: none; --pixel-sigma overrides it", flag="--noise-floor", scale=100.0,
                                check="nonneg", metavar="PCT")
    huber: float = 2.0
    bone_sigma: float = 0.001
    neck_pelvis_sigma: float = 0.002
    shoulder_sigma: float = 0.005
    accel_scale: float = 1.0
    speed_scaled: bool = True
    knowledge: bool = True
    priors: WalkerPriors = WalkerPriors()
    floor: bool = True
    floor_sigma: float = 0.01
    temper_px: float = 1.0
    head: bool = True
    rounds: int = 3
    max_steps: int = 100
    window: int = 256
    overlap: int = 32
    strict: bool = option(False, "a refinement that stops without converging is an error (exit 2) instead "
                          "of a warning", flag="--strict")
    tol: float = 1e-5
    limits: bool = True
    joint_limits: JointLimits = JointLimits()
    limit_sigma_deg: float = 1.0
    fit_lengths: bool = option(False, "fit the segment lengths to the detector's points, one set for the "
                               "sequence with the given lengths as a prior (a few cm for the girdles, 1.5 cm "
                               "for the long bones, each change bounded at 2.5 of them; result.json's refine block "
                               "reports them). Experimental: on a real OpenPose trial the fitted lengths made the "
                               "answer worse than the given ones (RESULTS.md in the source repository); "
                               "--hold-lengths holds every frame to the given lengths",
                               flag="--fit-lengths/--hold-lengths")
    girdles: Girdles = option("hold", "the girdles (shoulder and hip widths) of the 2-D points: 'hold' holds every "
                              "frame to the given widths; 'fit' estimates them over the sequence within a few cm of "
                              "the given ones (a detector's hip and shoulder points lie outside the joint centres) "
                              "and gives the joints at the given widths. Experimental: it helps where the points' "
                              "girdles are centimetres off and the noise small, and made a real OpenPose trial "
                              "worse (RESULTS.md in the source repository)", flag="--girdles")
    girdle_tol: float = 0.03
    torso_tol: float = 0.02
    limb_tol: float = 0.015
    stature_tol: float = 0.005
    length_bound: float = 2.5
    detector_format: DetectorFormat = "anatomical"

    def __post_init__(self):
        _check_choices(self)
        if self.pixel_sigma is not None:
            object.__setattr__(self, "pixel_sigma", check_number("pixel_sigma (px)", self.pixel_sigma, positive=True))
        object.__setattr__(self, "noise_floor", check_number("noise_floor", self.noise_floor))
        if not 0 <= self.noise_floor < 0.2:
            raise InputError(f"refine: noise_floor is a share of the person's image height in [0, 0.2), got "
                             f"{self.noise_floor!r}")
        for name in ("huber", "bone_sigma", "neck_pelvis_sigma", "shoulder_sigma", "accel_scale", "floor_sigma", "temper_px",
                     "tol", "limit_sigma_deg", "girdle_tol", "torso_tol", "limb_tol", "stature_tol", "length_bound"):
            object.__setattr__(self, name, check_number(name, getattr(self, name), positive=True))
        for name, lo in (("rounds", 1), ("max_steps", 1), ("window", 8), ("overlap", 0)):
            v = getattr(self, name)
            if not _is_int(v) or v < lo:
                raise InputError(f"refine: {name} must be an integer >= {lo}, got {v!r}")
        if self.overlap >= self.window // 2:
            raise InputError(f"refine: overlap ({self.overlap}) must be under half the window ({self.window})")


#: The groups whose fields ``Settings`` also takes as flat keywords.
_FLAT = ("candidates", "search")


@dataclasses.dataclass(frozen=True, init=False)
class Settings:
    """All the settings of a run (see the module docstring).

    ``Settings(candidates=..., search=..., selection=..., refine=...)``; any field of
    ``CandidateSettings`` or ``SearchSettings`` may also be given as a keyword
    (``Settings(solver="dp", merge_below=0.0)``) and replaces that field of the group given (or of
    the default group).
    """

    candidates: CandidateSettings
    search: SearchSettings
    selection: RuleSettings
    refine: RefineSettings

    def __init__(self, candidates: CandidateSettings | None = None, search: SearchSettings | None = None,
                 selection: RuleSettings | None = None, refine: RefineSettings | None = None, **flat):
        groups = {"candidates": candidates or CandidateSettings(), "search": search or SearchSettings(),
                  "selection": selection or RuleSettings(), "refine": refine or RefineSettings()}
        for group in _FLAT:
            names = {f.name for f in dataclasses.fields(groups[group])}
            mine = {k: flat.pop(k) for k in list(flat) if k in names}
            if mine:
                groups[group] = dataclasses.replace(groups[group], **mine)
        if flat:
            raise TypeError(f"Settings got unexpected keyword argument(s) {', '.join(sorted(flat))}")
        for name, value in groups.items():
            object.__setattr__(self, name, value)
