"""The detector issue's synthetic check (``benchmarks/detector_check.py``): per walk the detector's
run and the matched run with the same noise draw, worst ratio first, an unfinished pair left out."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))     # the repository's benchmarks package

from benchmarks import detector_check, fidelity  # noqa: E402


def _run(walk, kind, rootrel, lean=2.0, sigma=3.0, error=None):
    stage = {"rootrel_mpjpe_mm": rootrel, "pa_mpjpe_mm": rootrel / 2, "mpjpe_mm": rootrel * 1.5,
             "lean_error_deg": lean, "lean_to_camera_deg": -lean}
    r = dict(walk=walk, kind=kind, refined=stage, discrete=stage, pixel_sigma=sigma, point_error_px=4.0)
    return dict(r, error=error) if error else r


def test_the_runs_pair_each_walk_with_the_same_seed_and_the_detectors_floor():
    specs = detector_check.runs(("07_03", "bandai:sad"))
    assert [(s["walk"], s["kind"]) for s in specs] == [("07_03", "detector"), ("07_03", "matched"),
                                                        ("bandai:sad", "detector"), ("bandai:sad", "matched")]
    det, matched = specs[:2]
    assert det["detector"] == "synthetic-openpose" and matched["detector"] == "anatomical"
    assert matched["flags"] == ["--detector-noise", "0.01", "--detector-noise-frames", "3", "--noise-floor", "1"]
    assert {k: det[k] for k in ("seed", "sigma", "view")} == {k: matched[k] for k in ("seed", "sigma", "view")}
    assert fidelity._key(det) != fidelity._key(matched)          # both kept by a resumed sweep


def test_the_table_puts_the_worst_ratio_first_and_counts_the_goal():
    runs = [_run("a", "detector", 40.0), _run("a", "matched", 40.0), _run("b", "detector", 90.0, lean=12.0),
            _run("b", "matched", 45.0), _run("c", "detector", 10.0), _run("c", "matched", 0.0, error="boom")]
    md = detector_check.tables(runs)
    rows = [line for line in md.splitlines() if line.startswith("| ") and not line.startswith("| walk")]
    assert [r.split(" | ")[0] for r in rows] == ["| b", "| a"]            # c's pair is unfinished
    assert "90.0 / 45.0 (2.00)" in rows[0] and "12.0 / 2.0" in rows[0]
    assert "3.00 / 4.00 (0.75)" in rows[0]
    assert "Worst ratio 2.00 (b), mean 1.50, over 2 walks; 1 within 1.3." in md
