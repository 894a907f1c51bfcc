"""The girdles' tolerances in the walker's frame: the shoulders' (``shoulder_girdle_deg``, 7.7
degrees, twice that in the discrete stage) and the hips' (``pelvis_girdle_deg``, 5.7), each
scaling its own girdle's rows only."""

import dataclasses

import numpy as np
import pytest

from gaitjax import Observations, synthetic_walk
from gaitjax._candidates.knowledge import DISCRETE_PRIORS, discrete_priors
from gaitjax._data.walker import WalkerParams
from gaitjax._metrics import evaluate
from gaitjax._model.body import JOINT_INDEX as J
from gaitjax._model.walker_priors import ITEMS, WalkerPriors, walker_residuals
from gaitjax._perception.walker_frame import frame_from_posture, window_half

ROWS = dict(ITEMS)


def _turned(x, up, pair, deg):
    """``x`` with the girdle ``pair``'s second joint turned ``deg`` about ``up`` around its first."""
    y = x.copy()
    a, b = J[pair[0]], J[pair[1]]
    v = y[:, b] - y[:, a]
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    along = (v @ up)[:, None] * up
    w = v - along
    y[:, b] = y[:, a] + along + c * w + s * np.cross(up, w)
    return y


def test_each_girdle_is_measured_in_its_own_tolerance():
    seq = synthetic_walk("front-right", frames=8, noise_px=0.0, seed=1,
                         params=WalkerParams(pelvis_rotation_deg=0.0, shoulder_rotation_deg=0.0))
    x = np.asarray(seq.joints3d, dtype=np.float64)
    up, forward = frame_from_posture(x, None, window_half(seq.fps))
    base = walker_residuals(x, up, forward)
    for pair, item, other, field in ((("RSH", "LSH"), "shoulder_girdle", "pelvis_girdle", "shoulder_girdle_deg"),
                                     (("RHP", "LHP"), "pelvis_girdle", "shoulder_girdle", "pelvis_girdle_deg")):
        y = _turned(x, up, pair, 12.0)
        for tol in (5.0, 10.0):
            priors = dataclasses.replace(WalkerPriors(), **{field: tol})
            r = walker_residuals(y, up, forward, priors)
            grew = np.linalg.norm(r[:, ROWS[item]], axis=-1) - np.linalg.norm(base[:, ROWS[item]], axis=-1)
            # a unit vector turned by 12 degrees moves by 2 sin 6 degrees: in units of tol
            assert grew == pytest.approx(2 * np.sin(np.radians(6.0)) / np.radians(tol), abs=0.35), (item, tol)
            np.testing.assert_allclose(r[:, ROWS[other]], walker_residuals(y, up, forward)[:, ROWS[other]])


def test_the_discrete_stage_doubles_the_shoulders_only():
    p = WalkerPriors()
    assert (p.shoulder_girdle_deg, p.pelvis_girdle_deg) == (7.7, 5.7)
    d = discrete_priors(p)
    assert d.shoulder_girdle_deg == 2 * p.shoulder_girdle_deg and d.pelvis_girdle_deg == p.pelvis_girdle_deg
    assert DISCRETE_PRIORS == d
    w = p.widened(2.0)
    assert (w.shoulder_girdle_deg, w.pelvis_girdle_deg) == (15.4, 11.4)


def test_a_girdle_turning_with_the_arms_keeps_its_shoulders_walking_away():
    """Walking away from a camera at 1 m with the shoulders counter-rotating 8 degrees, noise-free:
    at one tolerance of 5.7 degrees for both girdles in both stages the discrete stage took a
    shoulder's other depth where the girdle turned far (10.7 mm); at the shoulders' own 7.7, doubled
    there, 5.8 mm."""
    from gaitjax import Settings, interpret
    from gaitjax._settings import CandidateSettings, RefineSettings
    seq = synthetic_walk(180.0, frames=40, params=WalkerParams(shoulder_rotation_deg=8.0))
    s = Settings(candidates=CandidateSettings(walking_rules="walker", traits="walker"),
                 refine=RefineSettings(enabled=False))
    res = interpret(Observations(seq.joints2d, seq.head2d, seq.fps), seq.body, seq.camera, seq.head, s,
                    truth=seq.joints3d)
    m = evaluate(res, seq.joints3d)
    assert m["discrete"]["mpjpe_mm"] < 8.0, m["discrete"]["mpjpe_mm"]
