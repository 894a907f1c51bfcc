"""The refinement's segment lengths fitted to the points (the bordered banded solve, a girdle
mismatch that tilts a held torso, the detector offsets, the flags) and what it says when it
stops (``RefineResult.stop``)."""

import argparse
import json
import warnings

import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import pytest

from gaitjax import InputError
from gaitjax._continuous.banded import TimeBandedNormal, linear_triples
from gaitjax._continuous.refine import refine
from gaitjax._continuous.refine_problem import bound_excess
from gaitjax._continuous.segment_fit import (GIRDLES, GROUP_NAMES, TIE_TOL, TIES, anatomical, girdle_ties, girdled,
                                            length_prior)
from gaitjax._data.walker import WalkerParams, camera_pose, parse_view, walk_world
from gaitjax._model.body import JOINT_INDEX as J
from gaitjax._model.body import SEGMENT_NAMES, BodyModel, HeadModel
from gaitjax._model.camera import Camera
from gaitjax._model.detector_offsets import OFFSETS, prior_lengths
from gaitjax._settings import RefineSettings
from gaitjax.cli._options import REFINE, add_flags, settings_from
from gaitjax.cli.reconstruct import girdle_lines


@pytest.mark.parametrize("read_once", [False, True])
def test_bordered_solver_equals_a_dense_solve(read_once):
    """Unknowns (y [N, P], g [G]) with per-frame rows touching their frame and g, per-triple rows
    (linear) touching three frames, per-global rows touching g: TimeBandedNormal's Schur step is
    (J^T J + lam I)^{-1} J^T r of jax.jacfwd's dense Jacobian, with the triples probed each step
    or read once."""
    rng = np.random.default_rng(2)
    n, p, k, ru, rt = 9, 4, 3, 5, 3
    A, B = jnp.asarray(rng.normal(size=(ru, p))), jnp.asarray(rng.normal(size=(ru, k)))
    C, P = jnp.asarray(rng.normal(size=(rt, 3 * p))), jnp.asarray(rng.normal(size=(k + 1, k)))

    def res(u):
        y, g = u
        per_frame = jnp.tanh(y @ A.T + (B @ g)[None]) + 0.1 * y[:, :1] ** 2
        per_triple = jnp.concatenate([y[:-2], y[1:-1], y[2:]], -1) @ C.T + 0.5
        return per_frame, per_triple, jnp.sin(P @ g) + 0.2

    u = (jnp.asarray(rng.normal(size=(n, p))), jnp.asarray(rng.normal(size=k)))
    lam = 0.3
    r = res(u)
    op = lx.FunctionLinearOperator(lambda v: (jax.jvp(res, (u,), (v,))[1], jax.tree_util.tree_map(
        lambda a: jnp.sqrt(lam) * a, v)), jax.eval_shape(lambda: u))

    def flat(v):
        return jnp.concatenate([v[0].ravel(), v[1]])

    def unflat(z):
        return z[:n * p].reshape(n, p), z[n * p:]

    J = jax.jacfwd(lambda z: jnp.concatenate([a.ravel() for a in res(unflat(z))]))(flat(u))
    rv = jnp.concatenate([a.ravel() for a in r])
    dense = jnp.linalg.solve(J.T @ J + lam * jnp.eye(n * p + k), J.T @ rv)
    solver = TimeBandedNormal(linear_triples(lambda y: res((y, u[1]))[1], u[0]) if read_once else None)
    x, _, _ = solver.compute(solver.init(op, {}), (r, jax.tree_util.tree_map(jnp.zeros_like, u)), {})
    np.testing.assert_allclose(np.asarray(flat(x)), np.asarray(dense), rtol=1e-9, atol=1e-11)


def lean_deg(x, truth):
    """Angle (degrees) between the refined and the true pelvis-neck axis, per frame."""
    a, b = x[:, J["NCK"]] - x[:, J["PEL"]], truth[:, J["NCK"]] - truth[:, J["PEL"]]
    c = np.sum(a * b, -1) / np.linalg.norm(a, axis=-1) / np.linalg.norm(b, axis=-1)
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


@pytest.fixture(scope="module")
def wide():
    """A walker whose shoulders and hips are 6 cm wider than the lengths it is given (a detector's
    girdles), seen head-on, noise-free: ``(given body, true joints, 2-D points, camera)``."""
    given = BodyModel.default(1.75)
    tree = {name: given.length(name) for name in SEGMENT_NAMES[:13]}
    for name in ("NCK-RSH", "NCK-LSH", "PEL-RHP", "PEL-LHP"):
        tree[name] += 0.03
    true = BodyModel.from_tree_lengths(tree)
    jw, _ = walk_world(WalkerParams(fps=30.0), 24, true, HeadModel.default(1.75))
    Rc, centre = camera_pose(parse_view("front")[1], 0.5 * (jw[0, J["PEL"]] + jw[-1, J["PEL"]]), 5.0, 1.2, 0.0)
    x = (jw - centre) @ Rc.T
    cam = Camera()
    return given, x, cam.intrinsics().project(x), cam


@pytest.fixture(scope="module")
def fits(wide):
    """The refinements of ``wide`` from its truth: ``(held, fitted)`` lengths (the girdles held,
    and every length fitted)."""
    given, x, uv, cam = wide
    kw = dict(pixel_sigma=1.0, head=False, rounds=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)                  # held: stiff, out of steps
        held = refine(x, uv, given, cam, 30.0, girdles="hold", **kw)
    return held, refine(x, uv, given, cam, 30.0, fit_lengths=True, **kw)


def test_fitted_girdles_answer_at_the_given_widths(wide, fits):
    """With ``girdles="fit"`` the girdles of ``wide``'s points are fitted and the rest held: the torso stands (under 1.5 degrees, against the held girdles' lean), the widths come
    back within 1 cm of the points' +60 mm, no other group moves, and the answer is the points'
    body with its shoulders and hips moved 30 mm inwards to the given widths (``anatomical``),
    the fitted body beside it."""
    given, x, uv, cam = wide
    held, _ = fits
    res = refine(x, uv, given, cam, 30.0, pixel_sigma=1.0, head=False, rounds=1, girdles="fit")
    change = res.lengths["length_change_mm"]
    assert res.lengths["girdles_only"] and res.converged
    delta = np.array([change[n] for n in GROUP_NAMES]) / 1000.0
    for name in ("shoulder width", "hip width"):
        assert abs(change[name] - 60.0) < 10.0, change
    assert all(abs(change[n]) < 0.5 for n in GROUP_NAMES if n not in GIRDLES), change
    assert lean_deg(res.joints3d, x).mean() < 1.5 < 2.5 < lean_deg(held.joints3d, x).mean()
    np.testing.assert_allclose(res.joints3d, anatomical(res.detector_joints3d, delta), atol=1e-12)
    inner = anatomical(x, np.where(np.isin(GROUP_NAMES, ("shoulder width", "hip width")), 0.06, 0.0))
    err = lambda a, b: 1000 * np.linalg.norm(a - b, axis=-1).mean()         # noqa: E731
    assert err(res.detector_joints3d, x) < 30.0 and err(res.joints3d, inner) < 30.0 < 100.0 < err(held.joints3d, x)
    for a, b in (("RSH", "LSH"), ("RHP", "LHP")):
        width = np.linalg.norm(res.joints3d[:, J[a]] - res.joints3d[:, J[b]], axis=-1)
        np.testing.assert_allclose(width, given.length(f"{a}-{b}"), atol=0.005)
    for side, width in TIES:            # tied: each side follows its width (the default body: by half)
        assert abs(change[side] - 0.5 * change[width]) < 2.0, change
    assert held.detector_joints3d is None and held.lengths is None


def test_anatomical_moves_the_shoulders_and_hips_along_their_axes():
    """``anatomical``: each shoulder and hip moves by half its width's change towards the other,
    the rest stay; a negative change moves them apart; a zero change is the identity."""
    rng = np.random.default_rng(0)
    x = rng.normal(size=(5, 14, 3))
    d = np.zeros(len(GROUP_NAMES))
    np.testing.assert_array_equal(anatomical(x, d), x)
    d[GROUP_NAMES.index("shoulder width")], d[GROUP_NAMES.index("hip width")] = 0.04, -0.02
    y = anatomical(x, d)
    for (a, b), change in ((("RSH", "LSH"), 0.04), (("RHP", "LHP"), -0.02)):
        before = np.linalg.norm(x[:, J[a]] - x[:, J[b]], axis=-1)
        np.testing.assert_allclose(np.linalg.norm(y[:, J[a]] - y[:, J[b]], axis=-1), before - change)
        np.testing.assert_allclose(0.5 * (y[:, J[a]] + y[:, J[b]]), 0.5 * (x[:, J[a]] + x[:, J[b]]))
    rest = [i for i in range(14) if i not in (J["RSH"], J["LSH"], J["RHP"], J["LHP"])]
    np.testing.assert_array_equal(y[:, rest], x[:, rest])


def test_fitted_lengths_undo_the_lean_of_a_girdle_mismatch(wide, fits):
    """Held to the given girdles, the torso leans towards the camera to show the wider points
    (3.5 degrees mean, 6.5 worst, and the walker 150 mm off in depth); with the lengths fitted
    it stands as it did (under 1.5 degrees), the girdles come back within 1 cm of the truth's
    +60 mm, the stature as given, and the summary reports them."""
    given, x, uv, cam = wide
    held, fitted = fits
    assert lean_deg(held.joints3d, x).mean() > 2.5 and held.lengths is None
    assert lean_deg(fitted.joints3d, x).mean() < 1.5
    err = lambda r: 1000 * np.linalg.norm(r.joints3d - x, axis=-1).mean()     # noqa: E731
    assert err(fitted) < 30.0 < 100.0 < err(held)
    change = fitted.lengths["length_change_mm"]
    assert set(change) == set(GROUP_NAMES)
    for name in ("shoulder width", "hip width"):
        assert abs(change[name] - 60.0) < 10.0, change
    for name in ("pelvis-hip", "neck-shoulder"):
        assert abs(change[name] - 30.0) < 6.0, change
    assert abs(fitted.lengths["stature_change_mm"]) < 10.0
    assert fitted.lengths["fitted_lengths_m"]["RHP-LHP"] == pytest.approx(given.length("RHP-LHP") + change["hip width"]
                                                                          / 1000)
    assert fitted.max_length_residual_mm < 5.0                           # against the fitted lengths
    s = json.loads(json.dumps(fitted.summary()))
    assert s["lengths"]["length_change_mm"]["hip width"] == pytest.approx(change["hip width"])


def test_a_change_costs_nothing_inside_its_bound_and_its_excess_beyond():
    """The bound's residual is 0 inside ``centre ± bound`` and the excess (m) beyond, either way;
    the prior's bound is ``length_bound`` tolerances, and a held prior keeps it."""
    centre, bound = np.array([0.0, 0.01, -0.02]), np.array([0.03, 0.03, 0.015])
    np.testing.assert_allclose(bound_excess(np.array([0.029, -0.019, -0.034]), centre, bound), 0.0)
    np.testing.assert_allclose(bound_excess(np.array([0.05, -0.03, 0.0]), centre, bound), [0.02, 0.01, 0.005])
    s = RefineSettings(length_bound=2.0)
    prior = length_prior(BodyModel.default(1.75), s)
    np.testing.assert_allclose(prior.bound, 2.0 * prior.tol)
    np.testing.assert_allclose(prior.held(np.ones(9)).bound, prior.bound)
    with pytest.raises(InputError, match="length_bound"):
        RefineSettings(length_bound=0.0)


def test_a_change_beyond_its_bound_stops_at_it(wide):
    """The girdles 6 cm wider than given, the changes bounded at one tolerance (3 cm): the fit
    converges at the bounds (within 2 mm: the hinge is stiff, not hard) and reports them."""
    given, x, uv, cam = wide
    res = refine(x, uv, given, cam, 30.0, pixel_sigma=1.0, head=False, rounds=1, fit_lengths=True,
                 length_bound=1.0)
    change, bound = res.lengths["length_change_mm"], res.lengths["length_bound_mm"]
    for name in ("shoulder width", "hip width"):
        assert bound[name] == pytest.approx(30.0)
        assert 29.5 < change[name] < 32.0, change
    assert {"shoulder width", "hip width"} <= set(res.lengths["at_bound"])
    assert all(abs(c) <= bound[n] + 2.0 for n, c in change.items())
    assert res.converged


def test_detector_offsets_move_the_prior():
    body = BodyModel.default(1.75)
    assert prior_lengths(body, "anatomical") is body
    coco = prior_lengths(body, "coco")
    assert coco.length("RHP-LHP") - body.length("RHP-LHP") == pytest.approx(OFFSETS["coco"]["RHP-LHP"])
    small = BodyModel.default(1.40)
    assert prior_lengths(small, "mediapipe").length("RSH-LSH") - small.length("RSH-LSH") == pytest.approx(
        0.8 * OFFSETS["mediapipe"]["RSH-LSH"])                              # scaled with the walker
    s = RefineSettings(detector_format="openpose")
    prior = length_prior(body, s, prior_lengths(body, s.detector_format))
    assert prior.mean[GROUP_NAMES.index("hip width")] == pytest.approx(0.06)
    assert prior.mean[GROUP_NAMES.index("thigh")] + prior.mean[GROUP_NAMES.index("neck-pelvis")] == pytest.approx(0.0)
    with pytest.raises(InputError, match="keypoint format"):
        prior_lengths(body, "posenet")
    with pytest.raises(InputError, match="detector_format"):
        RefineSettings(detector_format="posenet")


def test_fit_and_hold_flags():
    parser = argparse.ArgumentParser()
    add_flags(parser, "reconstruct", REFINE)
    for argv, want in (([], False), (["--fit-lengths"], True), (["--fit-lengths", "--hold-lengths"], False)):
        assert settings_from(parser.parse_args(argv), "reconstruct", REFINE).refine.fit_lengths is want
    for argv, want in (([], "hold"), (["--girdles", "fit"], "fit")):
        assert settings_from(parser.parse_args(argv), "reconstruct", REFINE).refine.girdles == want
    with pytest.raises(InputError, match="girdles"):
        RefineSettings(girdles="free")


def test_the_summary_names_the_fitted_girdles(fits, wide):
    """``reconstruct``'s summary line on the girdles: the widths' changes, the groups at their
    bound, the first segment's of several; nothing where the girdles were held or all lengths fitted."""
    given, x, uv, cam = wide
    held, fitted = fits
    res = refine(x, uv, given, cam, 30.0, pixel_sigma=1.0, head=False, rounds=1, girdles="fit")
    block = json.loads(json.dumps(res.summary()))
    (line,) = girdle_lines(block)
    c = block["lengths"]["length_change_mm"]
    assert f"shoulder width {c['shoulder width']:+.0f} mm, hip width {c['hip width']:+.0f} mm" in line
    assert "at the bound" not in line and "segment" not in line
    two = dict(block, lengths=[dict(block["lengths"], at_bound=["hip width"]), block["lengths"]])
    assert "(segment 1 of 2)" in girdle_lines(two)[0] and "at the bound: hip width" in girdle_lines(two)[0]
    assert girdle_lines(held.summary()) == [] and girdle_lines(fitted.summary()) == []


def test_a_solve_out_of_steps_says_why_and_a_converged_one_says_so(fits):
    """Held, the mismatch does not converge in 100 steps: the result says max_steps, by how much
    the objective was still falling and which residuals dominate; the fitted one converged.  The
    blocks are JSON.  (``test_refine``'s one-step solve checks the warning.)"""
    held, fitted = fits
    stop = json.loads(json.dumps(held.summary()))["stop"]
    assert not held.converged and stop["reason"] == "max_steps" and not stop["converged"]
    assert "100 of 100 steps" in stop["detail"] and "falling by" in stop["detail"]
    assert stop["mean_step_decrease"] > 0
    assert sum(stop["shares"].values()) == pytest.approx(1.0) and stop["dominant"] in stop["shares"]
    assert fitted.converged and fitted.stop["reason"] == "converged" and fitted.stop["converged"]
    assert fitted.stop["shares"]["length_prior"] > 0 and held.stop["shares"]["length_prior"] == 0


def test_windows_share_one_set_of_lengths():
    """100 frames in two windows of 64: each fits its own change in the first round, the second
    round holds both to their frame-weighted mean, so every frame's segments end within a few mm of
    the one set reported."""
    given = BodyModel.default(1.75)
    tree = {name: given.length(name) for name in SEGMENT_NAMES[:13]}
    for name in ("PEL-RHP", "PEL-LHP"):
        tree[name] += 0.03
    jw, _ = walk_world(WalkerParams(fps=30.0), 100, BodyModel.from_tree_lengths(tree), HeadModel.default(1.75))
    Rc, centre = camera_pose(parse_view("front-right")[1], 0.5 * (jw[0, J["PEL"]] + jw[-1, J["PEL"]]), 5.0, 1.2, 0.0)
    x = (jw - centre) @ Rc.T
    cam = Camera()
    res = refine(x, cam.intrinsics().project(x), given, cam, 30.0, pixel_sigma=1.0, head=False, rounds=2,
                 window=64, overlap=16, fit_lengths=True)
    assert abs(res.lengths["length_change_mm"]["hip width"] - 60.0) < 10.0
    assert res.max_length_residual_mm < 3.0


@pytest.mark.parametrize("drops", [(0.0, 0.0), (0.05, 0.03)])
def test_girdled_widens_the_rigid_torso_and_hip(drops):
    """``girdled``: the lengths of the body whose shoulders and hips sit half each width's
    change further out, against ``BodyModel.from_tree_lengths``'s planar torso built with the
    wider half-widths (shoulder and hip drops kept); no change is the body itself."""
    given = BodyModel.default(1.75)
    tree = {name: given.length(name) for name in SEGMENT_NAMES[:13]}
    sd, hd = drops
    body = BodyModel.from_tree_lengths(tree, shoulder_drop=sd, hip_drop=hd)
    np.testing.assert_allclose(girdled(body, np.zeros(len(GROUP_NAMES))).lengths, body.lengths, atol=1e-12)
    d = np.zeros(len(GROUP_NAMES))
    d[GROUP_NAMES.index("shoulder width")], d[GROUP_NAMES.index("hip width")] = 0.05, -0.02
    ws = 0.5 * body.length("RSH-LSH") + 0.025
    wh = 0.5 * body.length("RHP-LHP") - 0.01
    wide = dict(tree, **{"NCK-RSH": np.hypot(ws, sd), "NCK-LSH": np.hypot(ws, sd), "PEL-RHP": np.hypot(wh, hd),
                         "PEL-LHP": np.hypot(wh, hd)})
    want = BodyModel.from_tree_lengths(wide, shoulder_drop=sd, hip_drop=hd)
    np.testing.assert_allclose(girdled(body, d).lengths, want.lengths, atol=1e-9)


@pytest.mark.parametrize("drops", [(0.0, 0.0), (0.05, 0.03)])
def test_girdle_ties_move_each_side_with_its_width(drops):
    """``girdle_ties``: each side's length changes with its width as a shoulder or hip moved out
    along its girdle does (d/dw of hypot(w/2, drop) = (w/4) / hypot(w/2, drop): 1/2 without a
    drop), and the prior holds the rows at 0 within ``TIE_TOL``; the groups held or fitted alone
    have no ties."""
    given = BodyModel.default(1.75)
    tree = {name: given.length(name) for name in SEGMENT_NAMES[:13]}
    sd, hd = drops
    body = BodyModel.from_tree_lengths(tree, shoulder_drop=sd, hip_drop=hd)
    rows = girdle_ties(body)
    for k, ((side, width), drop) in enumerate(zip(TIES, drops)):
        half = 0.5 * body.length("RSH-LSH" if width == "shoulder width" else "RHP-LHP")
        want = np.zeros(len(GROUP_NAMES))
        want[GROUP_NAMES.index(side)], want[GROUP_NAMES.index(width)] = 1.0, -0.5 * half / np.hypot(half, drop)
        np.testing.assert_allclose(rows[k], want, atol=1e-6)
    s = RefineSettings()
    A, b, t = length_prior(body, s, girdles_only=True).rows()
    np.testing.assert_allclose(A[-2:], rows)
    assert (b[-2:] == 0).all() and (t[-2:] == TIE_TOL).all()
    assert len(length_prior(body, s).rows()[0]) == len(GROUP_NAMES) + 1


@pytest.mark.parametrize("argv, want", [([], "hold"), (["--detector", "synthetic-openpose"], "hold"),
                                        (["--girdles", "fit"], "fit"),
                                        (["--detector", "openpose-real", "--girdles", "fit"], "fit")])
def test_evaluate_holds_the_girdles_unless_told_and_its_reconstruct_command_says_so(argv, want):
    """evaluate holds the girdles by default, as reconstruct and demo do; ``--girdles fit``
    fits them, and evaluate's reconstruct command passes that on."""
    from gaitjax.cli import build_parser
    from gaitjax.cli.demo import FLAGS as DEMO
    from gaitjax.cli.evaluate import evaluate_settings, reconstruct_command
    from gaitjax.cli.reconstruct import FLAGS
    args = build_parser().parse_args(["evaluate", "walk.bvh", *argv])
    girdles = evaluate_settings(args).refine.girdles
    assert girdles == want
    cmd = reconstruct_command("exp", 30.0, args, 0.0, None, girdles)
    assert ("--girdles fit" in cmd) is (want == "fit")
    assert settings_from(build_parser().parse_args(cmd.split()[1:]), "reconstruct", FLAGS).refine.girdles == want
    assert settings_from(build_parser().parse_args(["demo"]), "demo", DEMO).refine.girdles == "hold"
