"""The command line: JSON on stdout, files under --out, one-line errors with exit status 2."""

import json
import subprocess
import sys

import numpy as np
import pytest

from gaitjax.cli import main

REQUIRED = ("frames", "view", "noise_px", "candidates_per_frame", "candidate_recall", "oracle_mpjpe_mm",
            "label_accuracy", "mpjpe_mm", "gross_error_rate", "per_joint_error_mm", "astar", "exact",
            "true_path_cost")


def test_demo_json_and_files(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["demo", "--view", "front-right", "--frames", "9", "--solver", "both", "--json", "--quiet",
                 "--out", str(out)]) == 0
    captured = capsys.readouterr()
    result = json.loads(captured.out)            # exactly one JSON object, nothing else
    for key in REQUIRED:
        assert key in result, key
    assert set(result["astar"]) >= {"cost", "path", "nodes_expanded"}
    assert set(result["exact"]) >= {"cost", "path"}
    assert result["frames"] == 9 and len(result["candidates_per_frame"]) == 9
    assert set(result["per_joint_error_mm"]["RKN"]) == {"mean", "var"}
    assert abs(result["astar"]["cost"] - result["exact"]["cost"]) <= 1e-6 * result["exact"]["cost"]
    # the walker's feet, noise-free, from the refined ankles (a few mm off): within a centimetre
    assert result["feet"]["frames"] == {k: 9 for k in ("RHE", "RTO", "LHE", "LTO")}
    assert result["feet"]["error_mm"] < 10 and result["feet"]["ankle_rmse_deg"] < 3
    assert np.load(out / "joints3d.npz")["feet3d"].shape == (9, 4, 3)
    names = {p.name for p in out.iterdir()}
    assert names == {"result.json", "per_joint_errors.md", "stick_figures.png", "joints3d.npz"}
    assert json.loads((out / "result.json").read_text())["mpjpe_mm"] == result["mpjpe_mm"]
    assert (out / "stick_figures.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| Right knee (RKN) |" in (out / "per_joint_errors.md").read_text()


@pytest.mark.parametrize("argv, message", [
    (["demo", "--view", "sideways"], "unknown view 'sideways'"),
    (["demo", "--frames", "2"], "expected an integer >= 3"),
    (["demo", "--noise-px", "-1"], "non-negative"),
    (["demo", "--fps", "nan"], "positive number"),
    (["demo", "--k", "0"], "expected an integer >= 1"),
])
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, argv, message):
    out = tmp_path / "never"
    with pytest.raises(SystemExit) as exc:
        code = main(argv + ["--out", str(out), "--quiet"])
        raise SystemExit(code)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()


def test_console_script_error_has_no_traceback(tmp_path):
    """The installed entry point: one line on stderr, status 2, no partial output."""
    out = tmp_path / "x"
    proc = subprocess.run([sys.executable, "-m", "gaitjax.cli", "demo", "--view", "nowhere", "--out", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_help_explains(capsys):
    with pytest.raises(SystemExit):
        main(["demo", "--help"])
    text = capsys.readouterr().out
    for flag in ("--view", "--frames", "--fps", "--noise-px", "--seed", "--k", "--out", "--json"):
        assert flag in text
