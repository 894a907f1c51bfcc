"""Pieces the commands share: value checks of options, output folders, progress, JSON on
stdout, and ``Run``, the frame of every command that interprets a sequence."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from .._errors import InputError, RefineError
from .._model.body import FOOT_POINTS, JOINTS
from .._perception.root import ROOT_SOURCES
from .._pipeline import interpret
from .._report.output import write_outputs
from ._signals import check as check_interrupt


def float_where(ok, expected: str, words: tuple[str, ...] = ()):
    """An argparse type: a float for which ``ok(value)`` holds (NaN and infinities never do), or
    one of ``words`` as it is; else the error "expected <expected>"."""
    def parse(text: str):
        if text in words:
            return text
        try:
            v = float(text)
        except ValueError:
            v = float("nan")
        if not (math.isfinite(v) and ok(v)):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return v
    return parse


def positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v


def nonneg_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v) or v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative number, got {text!r}")
    return v


def int_at_least(lo: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"expected an integer >= {lo}, got {v}")
        return v
    return parse


def output_dir(out: str | None, prefix: str) -> Path:
    """The output folder: ``out`` (created if missing) or a fresh ``prefix-<time>`` folder."""
    if out is None:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        path = Path(f"{prefix}-{stamp}")
        n = 1
        while path.exists():
            n += 1
            path = Path(f"{prefix}-{stamp}-{n}")
    else:
        path = Path(out)
        if path.exists() and not path.is_dir():
            raise InputError(f"--out {out}: exists and is not a folder")
    return path


def make_dir(path: Path) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create output folder {path}: {exc.strerror}") from None
    return path


def write_files(out: Path, files: dict) -> None:
    """``write_outputs`` into the folder ``out`` (created), after the interrupt checkpoint
    (``_signals.check``): a run whose interrupt was lost writes nothing."""
    check_interrupt()
    write_outputs(make_dir(out), files)


class Progress:
    """A tqdm bar on stderr (frames/s and the time left), or nothing with ``quiet``.

    ``Progress(total, desc, quiet)`` opens one bar, which ``progress(n)`` moves on;
    ``stage(name, total)`` (``_progress.stage``'s protocol) closes the bar of the stage before
    and opens the next one, so the candidates, the exact DP and the refinement each get theirs;
    ``prefix`` goes before every stage's name.  Every step and every stage is a checkpoint
    (``_signals.check``) where an interrupt whose exception was lost ends the run."""

    def __init__(self, total: int | None, desc: str, quiet: bool, prefix: str = ""):
        self.bar, self.quiet, self.prefix = None, quiet, prefix
        if total is not None:
            self.stage(desc, total)

    def stage(self, name: str, total: int):
        check_interrupt()
        self.close()
        if not self.quiet:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=self.prefix + name, file=sys.stderr, leave=False, unit="frame")
        return self

    def __call__(self, n: int) -> None:
        check_interrupt()
        if self.bar is not None:
            self.bar.update(n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def read_feet3d(npz: Path, frames: int) -> np.ndarray | None:
    """``float64[frames, 4, 3]``: the feet (``FOOT_POINTS``) of a reconstruction's ``joints3d.npz``,
    or None where it has none (or there is no such file); InputError where they cannot be read or
    their shape does not fit ``frames``."""
    if not npz.is_file():
        return None
    try:
        with np.load(npz) as z:
            feet = np.asarray(z["feet3d"], dtype=np.float64) if "feet3d" in z else None
    except (OSError, ValueError) as err:
        raise InputError(f"{npz}: cannot read feet3d: {err}") from None
    if feet is not None and feet.shape != (frames, len(FOOT_POINTS), 3):
        raise InputError(f"{npz}: feet3d has shape {feet.shape}, expected [{frames}, {len(FOOT_POINTS)}, 3]")
    return feet


def log(msg: str, quiet: bool = False) -> None:
    if not quiet:
        print(msg, file=sys.stderr)


def print_json(obj) -> None:
    sys.stdout.write(json.dumps(obj) + "\n")
    sys.stdout.flush()


def add_output_flags(p, prefix: str) -> None:
    """``--out``, ``--json`` and ``--quiet``, shared by every command."""
    p.add_argument("--out", default=None, help=f"output folder (default: a fresh {prefix}-<time>)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout, nothing else")
    p.add_argument("--quiet", action="store_true", help="no progress bar or log on stderr")


class Run:
    """One command's run: its clock and output folder, ``interpret`` with a progress bar, and at
    the end the timings, the files (written only when all exist) and the JSON or text on stdout.

    ``prefix`` names the fresh output folder when ``--out`` is not given."""

    def __init__(self, args, prefix: str):
        self.args = args
        self.t_start = time.perf_counter()
        self.out = output_dir(args.out, prefix)

    def interpret(self, obs, body, camera, head, settings, **kw):
        """``interpret(obs, body, camera, head, settings, **kw)`` with a progress bar on stderr."""
        bar = Progress(None, "", self.args.quiet)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", RuntimeWarning)
            try:
                return interpret(obs, body, camera, head, settings, progress=bar, **kw)
            except RefineError as exc:
                raise InputError(f"--strict: {exc}") from None
            finally:
                bar.close()
                for w in caught:
                    log(f"warning: {w.message}", self.args.quiet or self.args.json)

    def stamp(self, result: dict, timings: dict) -> None:
        """Add ``timings_s``, ``run_time_s`` and ``out`` to the result."""
        result["timings_s"] = {k: round(v, 3) for k, v in timings.items()}
        result["run_time_s"] = round(time.perf_counter() - self.t_start, 3)
        result["out"] = str(self.out)

    def finish(self, result: dict, files: dict, text: list[str]) -> int:
        """Write ``files`` and ``result.json`` under the output folder, then print the JSON
        (``--json``) or ``text``; returns the exit status."""
        files["result.json"] = json.dumps(result, indent=2) + "\n"
        write_files(self.out, files)
        if self.args.json:
            print_json(result)
        else:
            print("\n".join(text))
        log(f"done in {result['run_time_s']:.1f} s", self.args.quiet or self.args.json)
        return 0


def knowledge_lines(refine: dict) -> list[str]:
    """The summary's line on where the refined answer breaks the walking knowledge (``result.json``'s
    ``refine.knowledge``); none where it holds in every frame."""
    k = refine.get("knowledge") or {}
    if not k.get("frames"):
        return []
    seen = sum(f is not None for f in k["per_frame"])
    items = ", ".join(f"{name} {n}" for name, n in sorted(k["by_item"].items(), key=lambda kv: -kv[1]))
    return [f"walking knowledge broken by more than {k['within']:g} tolerances in {k['frames']} of {seen} frame(s): "
            f"{items} (not walking as the knowledge has it; refine.knowledge in result.json)"]


def summary_lines(result: dict) -> list[str]:
    """The human-readable summary of a run that was evaluated against the truth."""
    out = [
        f"frames {result['frames']}, view {result.get('view', '-')}, noise {result.get('noise_px', 0):g} px",
        f"candidates per frame: median {int(np.median(result['candidates_per_frame']))}, "
        f"max {max(result['candidates_per_frame'])}; candidate recall {result['candidate_recall']:.3f}",
        f"label accuracy {result['label_accuracy']:.3f}; MPJPE {result['mpjpe_mm']:.1f} mm "
        f"(oracle {result['oracle_mpjpe_mm']:.1f} mm); gross errors {100 * result['gross_error_rate']:.1f} %",
    ]
    if "exact" in result:
        out.append(f"exact DP cost {result['exact']['cost']:.4f}")
    if "astar" in result:
        out.append(f"A* cost {result['astar']['cost']:.4f}, nodes expanded {result['astar']['nodes_expanded']}")
    if "paths" in result:
        sel = result["selected"]
        out.append(f"revised A*: {len(result['paths'])} paths, costs {result['paths'][0]['cost']:.4f} .. "
                   f"{result['paths'][-1]['cost']:.4f}; rules 3-5 select path {sel + 1}: {result['selection_reason']}")
    if result.get("true_path_cost") is not None:
        out.append(f"true path cost {result['true_path_cost']:.4f}")
    for name in ("discrete", "refined"):
        if name in result:
            m, b = result[name], result[name]["budget"]
            out.append(f"{name}: MPJPE {m['mpjpe_mm']:.1f} mm, root-relative {m['rootrel_mpjpe_mm']:.1f}, PA "
                       f"{m['pa_mpjpe_mm']:.1f}, root {m['root_error_mm']:.1f}, gross {100 * m['gross_error_rate']:.1f} %"
                       f" (budget: root {b['root_mm']:.1f}, flips {b['flip_mm']:.1f}, in basin {b['in_basin_mm']:.1f})")
    if "refine" in result:
        r = result["refine"]
        source = result.get("pixel_sigma_from")
        source = f" ({source})" if isinstance(source, str) else ""
        out.append(f"refinement: pixel noise {r['sigma_px']:.2f} px{source}, objective {r['objective_before']:.4g} -> "
                   f"{r['objective_after']:.4g} in {r['iterations']} steps, reprojection rms "
                   f"{r['reprojection_rms_px']:.2f} px, max length residual {r['max_length_residual_mm']:.2f} mm, "
                   f"unreliable frames {r['unreliable_frames'] or 'none'}")
        out += knowledge_lines(r)
    if "soft_value" in result:
        p = np.asarray(result["label_probability"])
        out.append(f"soft value {result['soft_value']:.4f} (gamma {result['soft_gamma']:g}); chosen-label "
                   f"probability: median {np.median(p):.3f}, min {p.min():.3f}")
    return out


def observed_report(interp) -> dict:
    """What ``result.json`` says of what the camera showed: the root's source per frame
    (``root_source``, ``root.ROOT_SOURCES``) and the frames of each (``root_sources``), the head
    pose's RMS over the frames where the head was seen (``head_pose_rms_px``, null where it never
    was; ``head_seen_frames``), and the frames where each joint was not observed and so inferred
    (``inferred``: ``{joint: [frames]}``, only the joints with any)."""
    pose = interp.head_pose
    n = len(pose.rms_px)
    seen = np.ones(n, bool) if pose.seen is None else np.asarray(pose.seen, bool)
    source = list(interp.root_source) if interp.root_source is not None else ["head"] * n
    inferred = np.zeros((n, len(JOINTS)), bool) if interp.inferred is None else interp.inferred
    return {
        "root_source": source,
        "root_sources": {s: source.count(s) for s in ROOT_SOURCES if s in source},
        "head_pose_rms_px": float(np.mean(pose.rms_px[seen])) if seen.any() else None,
        "head_seen_frames": int(seen.sum()),
        "inferred": {name: [int(f) for f in np.flatnonzero(inferred[:, j])] for j, name in enumerate(JOINTS)
                     if inferred[:, j].any()},
    }


def astar_exact_difference(result: dict) -> None:
    """Add ``astar_exact_relative_difference`` where both the exact DP and the A* ran."""
    if "exact" in result and "astar" in result:
        e, a = result["exact"]["cost"], result["astar"]["cost"]
        result["astar_exact_relative_difference"] = abs(a - e) / max(abs(e), 1e-300)
