"""One way of signalling failure (docs/design.md, "Failure"): errors under ``GaitjaxError``, and
``throw=`` on every search: raise, or a ``Result`` code with cost +inf and a path of -1."""

import argparse
import dataclasses

import numpy as np
import pytest

import gaitjax
import gaitjax_verify as verify
from gaitjax import (
    CandidateSettings, GaitjaxError, InputError, NoCandidateError, NoPathError, RefineError, RefineResult,
    RefineSettings, Result, RuleSettings, astar, batch_exact_dp, bounded_dp, default_knowledge, exact_dp,
    pad_batch, revised_astar, revised_astar_dense, select_path, stage_row_minima, to_kernel_layout,
)
from gaitjax._search import revised_astar as revised_module

DT = 1.0 / 30


def _dead(n=5, m=3, stage=2, seed=0):
    """Random postures whose transitions forbid every edge of one stage (frame stage -> stage + 1)."""
    rng = np.random.default_rng(seed)
    pos = 0.3 * rng.normal(size=(14, 3)) + 0.05 * rng.normal(size=(n, m, 14, 3))
    pair = np.zeros((n - 1, m, m))
    pair[stage] = np.inf
    unary = rng.random((n, m))
    return pos, np.asarray(to_kernel_layout(pos)), pair, unary


# ---- the error classes ---------------------------------------------------------------------

def test_one_hierarchy_in_errors():
    for cls in (InputError, NoCandidateError, NoPathError, RefineError):
        assert issubclass(cls, GaitjaxError) and cls.__module__ == "gaitjax._errors"
    assert issubclass(InputError, ValueError) and issubclass(NoPathError, InputError)
    assert issubclass(NoCandidateError, InputError)
    # a solve that does not converge is not bad input, and stays a RuntimeError
    assert issubclass(RefineError, RuntimeError) and not issubclass(RefineError, InputError)
    from gaitjax._continuous.refine import RefineError as from_refine
    assert gaitjax.RefineError is from_refine is RefineError
    assert {"GaitjaxError", "RefineError", "Result"} <= set(gaitjax.__all__)


def test_refine_result_reports_its_result():
    res = RefineResult(np.zeros((3, 14, 3)), 1.0, np.zeros(3), np.zeros((3, 3)), 2.0, 1.0, 1, False, [], 0.0, 0.0)
    assert res.result is Result.not_converged
    assert dataclasses.replace(res, converged=True).result is Result.successful


# ---- the searches: throw=True raises and names the stage, throw=False returns -1 -----------

def test_exact_dp_without_a_path():
    _, ab, pair, unary = _dead()
    with pytest.raises(NoPathError, match=r"frame 3 from frame 2 \(stage 2"):
        exact_dp(ab, pair, unary, DT)
    res = exact_dp(ab, pair, unary, DT, throw=False)
    cost, path = res                                    # still a pair
    assert cost == np.inf and path.dtype == np.int64 and path.tolist() == [-1] * 5
    assert res.result is Result.no_path
    assert exact_dp(ab, np.zeros_like(pair), unary, DT).result is Result.successful


def test_bounded_dp_without_a_path():
    _, ab, pair, unary = _dead(stage=0)
    with pytest.raises(NoPathError, match=r"frame 1 from frame 0"):
        bounded_dp(ab, pair, unary, DT)
    res = bounded_dp(ab, pair, unary, DT, throw=False)
    cost, path, stats = res
    assert cost == np.inf and path.tolist() == [-1] * 5 and res.result is Result.no_path
    assert stats.full > 0


def test_astar_path_is_never_none():
    pos, ab, pair, unary = _dead(stage=3)
    rowmin = stage_row_minima(ab, pair, unary, DT)
    with pytest.raises(NoPathError, match=r"frame 4 from frame 3"):
        astar(pos, pair, unary, DT, rowmin)
    res = astar(pos, pair, unary, DT, rowmin, throw=False)
    assert res.path is not None and res.path.tolist() == [-1] * 5 and res.path.dtype == np.int64
    assert res.cost == np.inf and res.result is Result.no_path
    ok = astar(pos, np.zeros_like(pair), unary, DT, stage_row_minima(ab, np.zeros_like(pair), unary, DT))
    assert ok.result is Result.successful and ok.path.min() >= 0


def test_revised_astar_without_a_path():
    pos, ab, pair, unary = _dead(stage=1)
    rowmin = stage_row_minima(ab, pair, unary, DT)
    with pytest.raises(NoPathError, match=r"frame 2 from frame 1"):
        revised_astar(pos, pair, unary, DT, rowmin, n=3)
    res = revised_astar(pos, pair, unary, DT, rowmin, n=3, throw=False)
    assert res.result is Result.no_path and len(res) == 0
    assert res.costs.shape == (0,) and res.paths.shape == (0, 5) and res.paths.dtype == np.int64


def test_revised_astar_dense_names_the_stage():
    C = np.zeros((3, 2, 2, 2))
    C[1] = np.inf
    with pytest.raises(NoPathError, match=r"reaches frame 3 \(stage 1"):
        revised_astar_dense(C, n=1)
    res = revised_astar_dense(C, n=1, throw=False)
    assert res.result is Result.no_path and res.paths.shape == (0, 5)


def test_revised_astar_max_paths(monkeypatch):
    """Delta mode with more paths within delta than it returns: an error, or the cheapest few."""
    monkeypatch.setattr(revised_module, "MAX_PATHS", 3)
    C = np.zeros((2, 2, 2, 2)) + np.arange(2)        # 16 paths of 4 frames, cost x2 + x3
    with pytest.raises(InputError, match="more than 3 paths lie within delta"):
        revised_astar_dense(C, delta=100.0)
    res = revised_astar_dense(C, delta=100.0, throw=False)
    assert res.result is Result.max_paths_reached and len(res) == 3
    want = verify.brute_force(C)[:3]
    assert [(float(c), tuple(int(x) for x in p)) for c, p in zip(res.costs, res.paths)] == want
    assert revised_astar_dense(C, n=3).result is Result.successful


def test_batch_names_the_sequence():
    _, ab, pair, unary = _dead(stage=2)
    live = (ab, np.zeros_like(pair), unary)
    batch = pad_batch([live, (ab, pair, unary)], DT)
    with pytest.raises(NoPathError, match=r"sequence 1: .*frame 3 from frame 2"):
        batch_exact_dp(batch)
    res = batch_exact_dp(batch, throw=False)
    costs, paths = res
    assert np.isfinite(costs[0]) and costs[1] == np.inf
    assert paths[1].tolist() == [-1] * 5 and paths[0].min() >= 0
    assert res.results == [Result.successful, Result.no_path]


def test_throw_false_never_hides_bad_arguments():
    pos, ab, pair, unary = _dead()
    with pytest.raises(InputError, match="n \\(number of paths\\)"):
        revised_astar(pos, pair, unary, DT, stage_row_minima(ab, pair, unary, DT), n=0, throw=False)
    with pytest.raises(InputError, match="how must be"):
        batch_exact_dp(pad_batch([(ab, pair, unary)], DT), how="pmap", throw=False)


# ---- values a user gives to the knowledge and the rules are InputErrors -------------------

@pytest.mark.parametrize("make", [
    lambda: select_path([]),
    lambda: default_knowledge(rigid_tol="wide"),
    lambda: default_knowledge(rule_weight=float("nan")),
    lambda: RuleSettings(rule3_tol=0.0),
    lambda: RuleSettings(rule4_tol="12 mm"),
    lambda: RuleSettings(still_deg=-1.0),
    lambda: CandidateSettings(merge_below="1 cm"),
    lambda: RefineSettings(rounds="three"),
])
def test_bad_rule_and_knowledge_values_raise_input_error(make):
    with pytest.raises(InputError):
        make()


# ---- the command line: every GaitjaxError is one line and exit status 2 --------------------

def _one_line_exit_2(capsys, code):
    assert code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    return err


def test_cli_strict_refine_error_exits_2(tmp_path, capsys, monkeypatch):
    import gaitjax.cli._common as common
    from gaitjax.cli import main

    def fail(*args, **kw):
        raise RefineError("refinement stopped without converging in 1 Levenberg-Marquardt steps")

    monkeypatch.setattr(common, "interpret", fail)
    err = _one_line_exit_2(capsys, main(["demo", "--frames", "3", "--quiet", "--out", str(tmp_path / "x")]))
    assert "--strict: refinement stopped without converging" in err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("error", [RefineError("did not converge"), NoPathError("no path: stage 3"),
                                   GaitjaxError("anything else")])
def test_cli_catches_every_gaitjax_error(capsys, monkeypatch, error):
    import gaitjax.cli as cli

    def build():
        parser = argparse.ArgumentParser(prog="gaitjax")
        sub = parser.add_subparsers(dest="command", required=True)

        def boom(args):
            raise error

        sub.add_parser("boom").set_defaults(func=boom)
        return parser

    monkeypatch.setattr(cli, "build_parser", build)
    err = _one_line_exit_2(capsys, cli.main(["boom"]))
    assert err.startswith("gaitjax boom: error: ") and str(error) in err
