"""``gaitjax paper`` and ``gaitjax demo --paths``: files, JSON, the shape of the finding, bad input."""

import json

import numpy as np
import pytest

from gaitjax import InputError, Settings
from gaitjax.cli import main


def _run_json(argv, capsys):
    rc = main(argv)
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    return json.loads(cap.out)          # exactly one JSON object on stdout


def test_paper_writes_tables_figures_and_consistent_findings(tmp_path, capsys):
    res = _run_json(["paper", "--out", str(tmp_path), "--json", "--quiet"], capsys)
    for i in range(1, 8):
        assert (tmp_path / f"table{i}.md").read_text().startswith("# Table")
    for i in range(5, 10):
        assert (tmp_path / f"fig{i}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((tmp_path / "findings.json").read_text())["experiments"] == res["experiments"]
    assert [e["experiment"] for e in res["experiments"]] == ["POS1", "POS2"]
    assert [a["params"] for e in res["experiments"] for a in e["astar"]] == ["(1,9,5)", "(1,9,3)", "(1,18,5)", "(1,18,8)"]
    for e in res["experiments"]:
        r = e["revised"]
        assert r["params"] == f"(1,{e['frames']},new)"
        costs = np.array(r["costs"])
        assert len(costs) == 8 and np.all(np.diff(costs) >= 0)
        assert costs[0] >= e["exact_cost"] * (1 - 1e-9)          # FR rule restricts the graph
        for a in e["astar"]:
            assert a["cost"] >= e["exact_cost"] * (1 - 1e-9)
        # the finding, recomputed from the per-path numbers: the true path is the one whose
        # label accuracy is 1 (on every frame the best candidate)
        acc = np.array(r["label_accuracy"])
        true_rank = int(np.flatnonzero(acc == 1.0)[0]) + 1 if (acc == 1.0).any() else None
        assert r["true_rank"] == true_rank
        assert r["cheapest_is_true"] == (true_rank == 1)
        assert r["selected_is_true"] == (true_rank == r["selected"])
        assert 1 <= r["selected"] <= 8 and r["selection_reason"]
    # the synthetic front-right walk: the true path is the cheapest, and rules 3-5 keep it
    pos2 = res["experiments"][1]["revised"]
    assert pos2["cheapest_is_true"] and pos2["selected_is_true"]
    table4 = (tmp_path / "table4.md").read_text()
    assert table4.count("\n| #") == 8 and "selected" in table4


def test_demo_paths_json(tmp_path, capsys):
    res = _run_json(["demo", "--view", "front-right", "--frames", "18", "--paths", "8", "--transitions", "fr",
                     "--solver", "dp", "--json", "--quiet", "--out", str(tmp_path)], capsys)
    paths = res["paths"]
    assert len(paths) == 8
    costs = [p["cost"] for p in paths]
    assert costs == sorted(costs)
    assert costs[0] == pytest.approx(res["exact"]["cost"], rel=1e-9)   # same transition set
    for p in paths:
        assert set(p) >= {"cost", "path", "rule_scores", "label_accuracy", "mpjpe_mm"}
        assert set(p["rule_scores"]) == {"rule3", "rule4", "rule5"} and len(p["path"]) == 18
    sel = res["selected"]
    assert 0 <= sel < 8 and paths[sel]["mpjpe_mm"] <= paths[0]["mpjpe_mm"]
    assert res["transitions"] == "fr" and res["fr_threshold_mm"] == 100.0
    assert json.loads((tmp_path / "result.json").read_text())["paths"] == paths


@pytest.mark.parametrize("argv", [
    ["demo", "--paths", "0"], ["demo", "--delta", "-1"], ["demo", "--fr-threshold-mm", "0"],
    ["demo", "--fr-threshold-mm", "x"], ["demo", "--transitions", "z"], ["paper", "--paths", "0"],
    ["paper", "--fr-threshold-mm", "-5"],
])
def test_bad_options_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert "error" in capsys.readouterr().err


@pytest.mark.parametrize("kw, msg", [
    (dict(paths=0), "n"), (dict(delta=-1.0), "delta"), (dict(delta=float("inf")), "delta"),
    (dict(transitions="fr", fr_threshold=0.0), "fr_threshold"), (dict(fr_threshold="x"), "fr_threshold"),
    (dict(transitions="new"), "transitions"),
])
def test_bad_settings(kw, msg):
    with pytest.raises(InputError, match=msg):
        Settings(**kw)
