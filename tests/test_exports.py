"""The gait exports, each read back: TRC (the repository's reader, a strict format check and OpenSim's
own TRCFileAdapter), MOT (nColumns with the time column; OpenSim), C3D (ezc3d), BVH (the project's
reader and bvhio, within 1 mm), gait.csv; ``gaitjax report``; report.html drawn by a headless Chromium
where one is installed (skipped otherwise; the page is loaded from a file with the network shut off)."""

import csv
import html
import io
import json
import shutil
import subprocess
import warnings

import numpy as np
import pytest

import gaitjax as gj
from gaitjax._data.bvh import forward_kinematics, parse_bvh
from gaitjax._data.trc import read_trc, trc_joints
from gaitjax._export import c3d as c3d_mod
from gaitjax._export.bvh_out import SKELETON, bvh_text
from gaitjax._export.mot import mot_text, read_mot
from gaitjax._export.outputs import gait_outputs
from gaitjax._export.trc import MARKERS, check_trc, joints_trc
from gaitjax._gait.analysis import analyse_gait
from gaitjax._gait.parameters import CSV_COLUMNS, gait_csv
from gaitjax.cli import main

from _extras import extra, missing


@pytest.fixture(scope="module")
def gait():
    seq = gj.synthetic_walk("front-right", frames=75)
    return analyse_gait(seq.joints3d, seq.fps)


def _with_hole(g):
    x = g.joints_lab.copy()
    x[5, gj.JOINTS.index("LEB")] = np.nan                 # a joint missing in one frame: an empty cell
    return x


def test_trc_has_opensim_s_five_header_lines_and_reads_back(gait, tmp_path):
    x = _with_hole(gait)
    text = joints_trc(x, gait.fps, first=7)
    check_trc(text)
    lines = text.split("\n")
    assert lines[1].split("\t") == ["DataRate", "CameraRate", "NumFrames", "NumMarkers", "Units", "OrigDataRate",
                                    "OrigDataStartFrame", "OrigNumFrames"]
    assert lines[5].startswith("8\t") and "\t\t" in lines[5 + 5] and "" not in lines[5:-1]
    for bad in (text.replace("\n8\t", "\n\n8\t"), text.replace("OrigNumFrames", "Orig")):
        with pytest.raises(ValueError):
            check_trc(bad)
    p = tmp_path / "joints.trc"
    p.write_text(text)
    trc = read_trc(p)                                                   # the repository's own reader
    back = trc_joints(trc, {j: MARKERS[j] for j in gj.JOINTS})
    np.testing.assert_allclose(back, x, atol=1e-6)
    assert np.isnan(back[5, gj.JOINTS.index("LEB")]).all() and trc.frame_numbers[0] == 8
    assert trc.times[0] == pytest.approx(7 / gait.fps, abs=1e-6)
    opensim = extra("opensim")
    table = opensim.TimeSeriesTableVec3(str(p))                         # OpenSim's TRCFileAdapter
    assert table.getNumRows() == len(x) and list(table.getColumnLabels()) == [MARKERS[j] for j in gj.JOINTS]
    assert table.getTableMetaDataAsString("Units") == "m"
    j = gj.JOINTS.index("RKN")
    for f in (0, 5, len(x) - 1):
        v = table.getRowAtIndex(f)[j]
        np.testing.assert_allclose([v[0], v[1], v[2]], x[f, j], atol=1e-6)
    hole = table.getRowAtIndex(5)[gj.JOINTS.index("LEB")]
    assert np.isnan(hole[0])
    assert list(table.getIndependentColumn())[0] == pytest.approx(7 / gait.fps, abs=1e-6)


def test_mot_counts_the_time_column_and_reads_back(gait, tmp_path):
    text = mot_text(gait.angles, gait.fps, start_s=0.5)
    assert f"nColumns={len(gait.angles) + 1}" in text and f"nRows={len(gait.joints_lab)}" in text
    t, back = read_mot(text)
    assert list(back) == list(gait.angles) and "ankle_angle_r" not in back     # absent, not a column of NaN
    np.testing.assert_allclose(t, 0.5 + np.arange(len(t)) / gait.fps, atol=1e-6)
    for k, v in gait.angles.items():
        np.testing.assert_allclose(back[k], v, atol=1e-6)
    with pytest.raises(gj.InputError, match="nColumns"):
        read_mot(text.replace(f"nColumns={len(gait.angles) + 1}", f"nColumns={len(gait.angles)}"))
    opensim = extra("opensim")
    p = tmp_path / "angles.mot"
    p.write_text(text)
    table = opensim.TimeSeriesTable(str(p))
    assert table.getNumRows() == len(t) and list(table.getColumnLabels()) == list(gait.angles)
    col = table.getDependentColumn("knee_angle_r")
    assert col[10] == pytest.approx(gait.angles["knee_angle_r"][10], abs=1e-6)


def test_c3d_reads_back_with_ezc3d(gait, tmp_path):
    ezc3d = extra("ezc3d")
    events = [dict(e.as_dict(), time_s=e.time_s) for e in gait.events]
    data = c3d_mod.c3d_bytes(gait.joints_lab, gait.fps, events)
    p = tmp_path / "joints.c3d"
    p.write_bytes(data)
    c = ezc3d.c3d(str(p))
    assert c["parameters"]["POINT"]["LABELS"]["value"] == [MARKERS[j] for j in gj.JOINTS]
    assert c["parameters"]["POINT"]["UNITS"]["value"] == ["mm"]
    assert c["parameters"]["POINT"]["RATE"]["value"][0] == gait.fps
    pts = np.transpose(c["data"]["points"][:3], (2, 1, 0)) / 1000.0
    np.testing.assert_allclose(pts, gait.joints_lab, atol=1e-6)
    ev = c["parameters"]["EVENT"]
    assert ev["USED"]["value"][0] == len(events)
    labels = [(ctx, lab) for ctx, lab in zip(ev["CONTEXTS"]["value"], ev["LABELS"]["value"])]
    assert labels == [({"R": "Right", "L": "Left"}[e["foot"]], {"HS": "Foot Strike", "TO": "Foot Off"}[e["event"]])
                      for e in events]
    np.testing.assert_allclose(ev["TIMES"]["value"][1], [e["time_s"] for e in events], atol=1e-5)


def test_bvh_reads_back_within_a_millimetre(gait, tmp_path):
    p = tmp_path / "joints.bvh"
    p.write_text(bvh_text(gait.joints_lab, gait.fps))
    b = parse_bvh(p)
    pos, _ = forward_kinematics(b)
    got = np.stack([pos[:, b.names.index(name)] for name, _, _ in SKELETON], 1) / 100.0
    want = gait.joints_lab[:, [gj.JOINTS.index(j) for _, j, _ in SKELETON]]
    assert np.abs(got - want).max() < 1e-3
    assert b.frame_time == pytest.approx(1 / gait.fps)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bvhio = extra("bvhio")
        root = bvhio.readAsHierarchy(str(p))
        for f in (0, len(want) // 2, len(want) - 1):
            root.loadPose(f)
            for joint, _, _ in root.layout():
                if joint.Name in b.names and not joint.Name.endswith("_End"):
                    i = [name for name, _, _ in SKELETON].index(joint.Name)
                    assert np.abs(np.array(joint.PositionWorld) / 100.0 - want[f, i]).max() < 1e-3, joint.Name


def test_gait_csv_has_one_row_per_step(gait):
    rows = list(csv.DictReader(io.StringIO(gait_csv(gait.steps))))
    assert len(rows) == len(gait.steps) >= 3 and tuple(rows[0]) == CSV_COLUMNS
    for r, s in zip(rows, gait.steps):
        assert r["foot"] == s["foot"] and float(r["step_length_m"]) == pytest.approx(s["step_length_m"], abs=1e-6)
        assert (r["stride_length_m"] == "") == (not np.isfinite(s["stride_length_m"]))


def test_gait_outputs_write_every_file_or_say_why_not(gait):
    seq = gj.synthetic_walk("front-right", frames=75)
    section, files, lines = gait_outputs(seq.joints3d, seq.fps, title="walker", points2d=seq.joints2d)
    want = {"report.html", "gait.csv", "angles.mot", "joints.trc", "joints.bvh"} | (
        {"joints.c3d"} if c3d_mod.available() else set())
    assert set(files) == want and section["leg_swap_frames"] == [] and "cadence" in lines[0]
    assert section["parameters"]["cadence_steps_min"]["n"] == len([s for s in gait.steps if s["included"]])
    section, files, lines = gait_outputs(seq.joints3d[:20], seq.fps, title="short")
    assert set(files) == {"report.html"} and "walk too short" in section["error"]
    assert "No gait analysis: walk too short" in files["report.html"] and lines[0].startswith("warning:")


def _reconstruction_folder(folder, joints3d, fps):
    """What ``gaitjax report`` reads of a ``reconstruct --out`` folder: joints3d.npz and result.json."""
    folder.mkdir()
    np.savez(folder / "joints3d.npz", joints3d=joints3d, fps=fps)
    (folder / "result.json").write_text(json.dumps({"input": "walk"}))
    return folder


def test_the_report_command_rebuilds_the_gait_files(tmp_path, capsys):
    seq = gj.synthetic_walk("front-right", frames=75)
    src = _reconstruction_folder(tmp_path / "recon", seq.joints3d, seq.fps)
    assert main(["report", str(src), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    want = gait_outputs(seq.joints3d, seq.fps, title="walk: 75 frames at 30 fps")[1]
    out = tmp_path / "out"
    assert {p.name for p in out.iterdir()} == set(want)
    for name in ("gait.csv", "angles.mot", "joints.trc", "joints.bvh", "report.html"):
        assert (out / name).read_text() == want[name], name
    capsys.readouterr()
    short = _reconstruction_folder(tmp_path / "short", seq.joints3d[:20], seq.fps)
    assert main(["report", str(short), "--out", str(tmp_path / "short_out")]) == 2   # one line, nothing written
    err = capsys.readouterr().err.strip()
    assert "walk too short" in err and "\n" not in err and not (tmp_path / "short_out").exists()
    assert main(["report", str(tmp_path / "nowhere")]) == 2
    assert "not a folder" in capsys.readouterr().err


#: A headless browser's names on Debian, Ubuntu and elsewhere.
BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
#: Before the page's own script: every uncaught error; after it: those and what report.js drew.
PROBE = ('<script>window.__errors=[];window.addEventListener("error",function(e){window.__errors.push(String(e.message))});'
         "</script>")
DONE = ('<script>document.body.setAttribute("data-probe",JSON.stringify({errors:window.__errors,'
        "drawn:window.gaitjaxReport?window.gaitjaxReport.drawn:null}))</script>")


def _drawn_in_a_browser(page: str, tmp_path) -> dict:
    """What report.js drew of ``page`` and the errors it threw, in a headless Chromium offline (the
    name resolver and a dead proxy stop any request); skips where no browser exists or starts."""
    exe = next((shutil.which(b) for b in BROWSERS if shutil.which(b)), None)
    if exe is None:
        missing("no Chromium/Chrome on PATH (.ci/run installs Debian's chromium)", "browser")
    assert "http://" not in page and "https://" not in page             # self-contained: nothing to fetch
    tmp_path.mkdir(exist_ok=True)
    f = tmp_path / "report.html"
    f.write_text(page.replace("<head>", "<head>" + PROBE, 1).replace("</body>", DONE + "</body>", 1))
    cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-extensions",
           "--disable-background-networking", "--disable-sync", "--disable-component-update",
           "--host-resolver-rules=MAP * ~NOTFOUND", "--proxy-server=127.0.0.1:9",
           f"--user-data-dir={tmp_path / 'profile'}", "--dump-dom", f.as_uri()]
    try:
        run = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        missing(f"{exe} did not run: {exc}", "browser")
    start = run.stdout.find('data-probe="')
    if start < 0:
        missing(f"{exe} gave no page (exit {run.returncode}): {run.stderr.strip()[-200:]}", "browser")
    start += len('data-probe="')
    return json.loads(html.unescape(run.stdout[start:run.stdout.index('"', start)]))


def test_report_html_draws_in_a_browser_without_errors(gait, tmp_path):
    seq = gj.synthetic_walk("front-right", frames=75)
    _, files, _ = gait_outputs(seq.joints3d, seq.fps, title="walker")
    got = _drawn_in_a_browser(files["report.html"], tmp_path / "gait")
    curves = files["report.html"].count("<canvas id=curve")
    assert got == {"errors": [], "drawn": {"curves": curves, "view": True, "timeline": True, "strip": True}}
    assert curves == 7                                                   # 8 plots, the ankle absent
    _, files, _ = gait_outputs(seq.joints3d[:20], seq.fps, title="short")   # the page that says why not
    got = _drawn_in_a_browser(files["report.html"], tmp_path / "short")
    assert got == {"errors": [], "drawn": {"curves": 0, "view": True, "timeline": False, "strip": True}}
