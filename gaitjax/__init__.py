"""gaitjax: knowledge-guided 3-D gait from one camera (Chen & Lee 1992) in JAX.

One public namespace over private stage subpackages, in the order the data flows:

- ``_model``: the body (joints, segments, labels, head model), the camera, the shared geometry
  (``two_depths``, ``positions_for_labels``, ``tree_positions``) and body frames (``torso_frame``);
- ``_perception``: the tracks' noise, gaps and outliers (``pixel_noise``, ``clean_tracks``), the
  head pose (``estimate_head_pose``), the root, and the walker's frame (``walker_frame``);
- ``_candidates``: the interpretation tree (``enumerate_tree``), the knowledge
  (``default_knowledge``), the candidate set (``build_candidates``), the transitions
  (``k_nearest``, ``fr_rule``);
- ``_search``: the triple-cost kernel (``triple_costs``) and the searches (``exact_dp``,
  ``bounded_dp``, ``batch_exact_dp``, ``astar`` with its row minima (``bounded_row_minima``),
  ``revised_astar``);
- ``_selection``: walking rules 3-5 (``rule_scores``, ``select_path``);
- ``_continuous``: the soft DP (``relax``), refinement (``refine``), calibration
  (``calibrate_lengths``);
- ``_feet``: heels and big toes in 3-D from the reconstructed ankles (``reconstruct_feet``);
- ``_data``: the synthetic walker (and walkers drawn from the population: ``random_walker``), BVH
  motion capture, keypoints (OpenPose BODY_25 and BODY_25B, COCO-17, MediaPipe:
  ``read_keypoints``, the walker tracked by ``track``), the side files and camera files with
  distortion (``read_camera_file``), calibrations of several cameras with their poses
  (``read_calibration``), TRC marker files (``read_trc``), the triangulation of calibrated cameras
  (``triangulate``), and the detector corruption model (``corrupt``, and what a detector calls the
  joints: ``DETECTORS``, ``detector_points``, ``smoothed_noise``);
- ``_report``: figures (``plot_sticks``), tables, atomic output.

``interpret`` (``_pipeline``) ties the stages together under one ``Settings`` (``_settings``);
``evaluate`` (``_metrics``) measures a result against the truth, ``score`` (``_scoring``) a
reconstruction against a 3-D reference, ``cost_terms`` (``_explain``)
splits its cost by term; ``gaitjax.cli`` is the command line.  docs/design.md describes the method and the conventions.

Failure (docs/design.md, "Failure"): every error raised on purpose is a ``GaitjaxError``, bad
input an ``InputError``; each search takes ``throw=True`` and, with ``throw=False``, returns
its result object with a ``Result`` code, a cost of +inf and a path of -1 instead of raising.
"""

from ._candidates.candidate_set import CandidateSet, build_candidates
from ._candidates.knowledge import Knowledge, default_knowledge
from ._candidates.transitions import all_pairs, fr_rule, k_nearest
from ._candidates.tree import Tree, enumerate_tree
from ._continuous.calibrate import Calibration, calibrate_lengths, length_errors_mm
from ._continuous.refine import RefineResult, refine
from ._continuous.soft_dp import SoftResult, relax, soft_value, soft_value_from_points
from ._data.bvh import parse_bvh
from ._data.bvh_joints import BvhJoints, load_bvh_joints
from ._data.corruption import DETECTORS, DetectorProfile, corrupt, detector_points, detector_view, smoothed_noise
from ._data.mocap import mocap_sequence
from ._data.model_json import read_camera, read_head_model, read_segments
from ._data.calibration import CalibratedCamera, read_calibrated_camera, read_calibration, select_camera
from ._data.camera_file import read_camera_file
from ._data.coco import read_coco
from ._data.formats import FORMATS, detect as detect_format, read_keypoints
from ._data.mediapipe import read_mediapipe
from ._data.openpose import openpose_frames, read_openpose
from ._data.people import Detections, Keypoints, assemble, track
from ._data.triangulate import keypoint_joints, triangulate, triangulate_folders
from ._data.trc import Trc, read_trc, to_world, trc_joints
from ._data.walker import VIEWS, SyntheticSequence, WalkerParams, synthetic_walk
from ._data.walker_population import WALKER_PRESETS, random_walker
from ._feet.feet import Feet, reconstruct_feet
from ._errors import GaitjaxError, InputError, NoCandidateError, NoPathError, RefineError, Result
from ._explain import cost_terms, with_labels_of
from ._metrics import error_budget, evaluate, field_metrics, joint_errors, procrustes_align
from ._model.body import (
    D, F, FOOT_POINTS, HEAD_POINTS, JOINTS, LABELLED_JOINTS, LIMBS, R, SEGMENT_NAMES, SEGMENTS, TREE_EDGES,
    BodyModel, HeadModel, segment_vectors,
)
from ._model.camera import Camera, Intrinsics
from ._model.distortion import Distortion, distort_pixels, undistort_pixels
from ._model.floor import Floor
from ._model.frames import flexion_deg, sagittal_angles, swing_deg, torso_frame
from ._model.geometry import angular_displacement_np, positions_for_labels, tree_positions, two_depths
from ._model.walker_priors import WalkerPriors, walker_residuals
from ._perception.headpose import HeadPose, estimate_head_pose, walking_direction
from ._perception.lengths import estimate_lengths, head_for_lengths
from ._perception.tracks import clean_tracks, pixel_noise
from ._perception.walker_frame import frame_from_posture, walker_frame
from ._pipeline import FirstAnswer, Interpretation, Observations, interpret
from ._scoring import score
from ._report.figures import plot_sticks
from ._search.astar import AStarResult, astar
from ._search.batch import Batch, BatchDPResult, batch_exact_dp, pad_batch
from ._search.bounded_dp import BoundedDPResult, BoundedDPStats, bounded_dp
from ._search.costs import path_cost_np, to_kernel_layout, triple_costs
from ._search.dp import DPResult, exact_dp, stage_row_minima
from ._search.row_minima import bounded_row_minima
from ._search.revised_astar import RevisedAStarResult, revised_astar, revised_astar_dense
from ._selection import Selection, paths_report, rule_scores, select_path
from ._settings import CandidateSettings, RefineSettings, RuleSettings, SearchSettings, Settings

__version__ = "0.1.0"

__all__ = [
    # the body, the camera, the geometry
    "D", "F", "R", "FOOT_POINTS", "HEAD_POINTS", "JOINTS", "LABELLED_JOINTS", "LIMBS", "SEGMENTS", "SEGMENT_NAMES",
    "TREE_EDGES", "BodyModel", "HeadModel", "Camera", "Intrinsics", "Floor", "segment_vectors", "two_depths",
    "positions_for_labels", "tree_positions", "angular_displacement_np", "torso_frame", "swing_deg",
    "flexion_deg", "sagittal_angles",
    # perception
    "HeadPose", "estimate_head_pose", "walking_direction", "pixel_noise", "clean_tracks", "walker_frame",
    "frame_from_posture", "WalkerPriors", "walker_residuals",
    # candidates and transitions
    "Tree", "enumerate_tree", "Knowledge", "default_knowledge", "CandidateSet", "build_candidates",
    "all_pairs", "k_nearest", "fr_rule",
    # search
    "to_kernel_layout", "triple_costs", "path_cost_np", "DPResult", "exact_dp", "stage_row_minima", "bounded_row_minima",
    "BoundedDPStats", "BoundedDPResult", "bounded_dp", "Batch", "pad_batch", "BatchDPResult", "batch_exact_dp",
    "AStarResult", "astar", "RevisedAStarResult", "revised_astar", "revised_astar_dense",
    # selection
    "Selection", "rule_scores", "select_path", "paths_report",
    # continuous
    "SoftResult", "relax", "soft_value", "soft_value_from_points", "RefineResult", "refine",
    "Calibration", "calibrate_lengths", "length_errors_mm",
    # feet
    "Feet", "reconstruct_feet",
    # the pipeline, its settings, evaluation
    "Settings", "CandidateSettings", "SearchSettings", "RuleSettings", "RefineSettings", "Observations",
    "FirstAnswer", "Interpretation", "interpret", "evaluate", "joint_errors", "field_metrics", "procrustes_align",
    "error_budget", "cost_terms", "with_labels_of", "score",
    # data
    "VIEWS", "WalkerParams", "SyntheticSequence", "synthetic_walk", "random_walker", "WALKER_PRESETS", "BvhJoints",
    "parse_bvh", "load_bvh_joints", "mocap_sequence", "corrupt", "DETECTORS", "DetectorProfile", "detector_points",
    "detector_view", "smoothed_noise", "Keypoints", "read_openpose", "openpose_frames", "read_camera",
    "read_segments", "read_head_model", "FORMATS", "detect_format", "read_keypoints", "read_coco", "read_mediapipe",
    "Detections", "assemble", "track", "read_camera_file", "Distortion", "distort_pixels", "undistort_pixels",
    "estimate_lengths", "head_for_lengths", "CalibratedCamera", "read_calibration", "read_calibrated_camera",
    "select_camera", "Trc", "read_trc", "trc_joints", "to_world", "triangulate", "triangulate_folders",
    "keypoint_joints",
    # report
    "plot_sticks",
    # errors and result codes
    "GaitjaxError", "InputError", "NoCandidateError", "NoPathError", "RefineError", "Result",
]
