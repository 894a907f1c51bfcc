"""The end-to-end benchmark's one store (``benchmarks/e2e.py``): a run replaces its own groups'
results and keeps the others', and the page names the run behind every group."""

import json
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))     # the repository's benchmarks package

from benchmarks import e2e  # noqa: E402


def _result(group, walk, frames, warm):
    spec = dict(sigma=0.0, fps=30.0, chain=1, full_check=False, walk=walk, view="front-right", frames=frames,
                group=group)
    new = {"spec": spec, "frames": frames, "m_median": 100, "m_max": 200, "cold_s": 10.0 + warm,
           "warm_s": warm, "timings": {"dp_s": 0.1}, "peak_rss_mb": 900.0}
    return {"spec": spec, "new": new, "same_optimum_as_baseline": None}


def _run(rid, commit, groups):
    return {"id": rid, "commit": commit, "date": "2026-12-24 12:00", "baseline": None, "groups": groups,
            "command": "python -m benchmarks e2e", "machine": {"cpus": 2, "jax": "0", "lscpu": {"Model name": "X"}}}


def test_a_run_replaces_its_groups_and_keeps_the_others(tmp_path):
    store = e2e.load_store(str(tmp_path))
    assert store == {"format": e2e.FORMAT, "runs": [], "results": []}
    first = [_result("marginal 30 fps", "07_03", f, w) for f, w in ((30, 3.0), (60, 5.0))]
    first += [_result("bandai", "bandai:sad", f, w) for f, w in ((60, 8.0), (240, 40.0))]
    store = e2e.merge(store, _run("a", "aaaaaaa", ["bandai", "marginal 30 fps"]), first)
    again = [_result("bandai", "bandai:sad", f, w) for f, w in ((60, 6.0), (240, 30.0))]
    again[1]["failures"] = ["bandai:sad front-right 0px 30fps 240x1: optimum differs from the full DP's"]
    store = e2e.merge(store, _run("b", "bbbbbbb", ["bandai"]), again)
    assert [r["run"] for r in store["results"]] == ["a", "a", "b", "b"]
    assert [x["groups"] for x in store["runs"]] == [["marginal 30 fps"], ["bandai"]]
    assert [r["new"]["warm_s"] for r in store["results"] if r["spec"]["group"] == "bandai"] == [6.0, 30.0]
    # a run whose groups were all measured again is dropped
    store = e2e.merge(store, _run("c", "ccccccc", ["marginal 30 fps"]), first[:2])
    assert [x["id"] for x in store["runs"]] == ["b", "c"]
    page = e2e.page(json.loads(json.dumps(store)))
    assert re.search(r"\| bandai +\| bbbbbbb.*\| 1 failed +\|", page)
    assert re.search(r"\| marginal 30 fps +\| ccccccc.*\| passed +\|", page)
    assert "aaaaaaa" not in page
    # the marginal rates are each group's own: (240 - 60) / (30 - 6) and (60 - 30) / (5 - 3)
    assert re.search(r"\| bandai bandai:sad +\| 7.5 +\|", page)
    assert re.search(r"\| marginal 30 fps 07_03 +\| 15 +\|", page)


def test_a_store_of_an_older_layout_is_started_anew(tmp_path, capsys):
    (tmp_path / e2e.STORE).write_text(json.dumps({"machine": {}, "results": [{"spec": {}}]}))
    assert e2e.load_store(str(tmp_path))["results"] == []
    assert "older layout" in capsys.readouterr().err
