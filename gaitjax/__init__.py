"""gaitjax: knowledge-guided 3-D gait from one camera (Chen & Lee 1992) in JAX.

The data flow, one stage a module: observations -> head pose (``estimate_head_pose``) ->
candidates (``enumerate_tree``, ``build_candidates``) with knowledge (``default_knowledge``) ->
transitions (``k_nearest``) -> costs (``triple_costs``) -> search (``exact_dp``, ``bounded_dp``, ``astar``) ->
``interpret`` ties them together; ``evaluate`` measures a result against the truth.
"""

from ._candidates.candidate_set import CandidateSet, build_candidates
from ._candidates.knowledge import Knowledge, default_knowledge
from ._candidates.transitions import all_pairs, fr_rule, k_nearest
from ._candidates.tree import Tree, enumerate_tree
from ._continuous.refine import RefineError, RefineResult, refine
from ._continuous.soft_dp import SoftResult, relax, soft_value, soft_value_from_points
from ._data.bvh import BvhJoints, load_bvh_joints, parse_bvh
from ._data.mocap import mocap_sequence
from ._data.model_json import read_camera, read_head_model, read_segments
from ._data.openpose import Keypoints, openpose_frames, read_openpose
from ._data.walker import VIEWS, SyntheticSequence, WalkerParams, synthetic_walk
from ._errors import InputError, NoCandidateError, NoPathError
from ._metrics import evaluate, joint_errors
from ._model.body import (
    D, F, HEAD_POINTS, JOINTS, LABELLED_JOINTS, LIMBS, R, SEGMENT_NAMES, SEGMENTS, TREE_EDGES,
    BodyModel, HeadModel, segment_vectors,
)
from ._model.camera import Camera
from ._model.frames import flexion_deg, swing_deg, torso_frame
from ._model.geometry import angular_displacement_np, positions_for_labels, tree_positions, two_depths
from ._perception.headpose import HeadPose, estimate_head_pose, walking_direction
from ._pipeline import Interpretation, Observations, interpret
from ._search.astar import AStarResult, astar
from ._search.batch import Batch, batch_exact_dp, pad_batch
from ._search.bounded_dp import BoundedDPStats, bounded_dp
from ._search.costs import path_cost_np, to_kernel_layout, triple_costs
from ._search.dp import exact_dp, stage_row_minima
from ._search.revised_astar import RevisedAStarResult, revised_astar, revised_astar_dense
from ._selection import Selection, paths_report, rule_scores, select_path
from ._settings import CandidateSettings, RefineSettings, RuleSettings, SearchSettings, Settings

__version__ = "0.1.0"

__all__ = [
    "RevisedAStarResult", "RuleSettings", "Selection", "fr_rule", "paths_report", "revised_astar",
    "revised_astar_dense", "rule_scores", "select_path",
    "AStarResult", "BodyModel", "Camera", "CandidateSet", "D", "F", "HEAD_POINTS", "HeadModel",
    "HeadPose", "InputError", "Interpretation", "JOINTS", "Knowledge", "LABELLED_JOINTS", "LIMBS",
    "NoCandidateError", "NoPathError", "Observations", "R", "SEGMENTS", "SEGMENT_NAMES", "Settings",
    "SyntheticSequence", "TREE_EDGES", "Tree", "VIEWS", "WalkerParams", "all_pairs",
    "angular_displacement_np", "astar", "build_candidates", "default_knowledge", "enumerate_tree",
    "estimate_head_pose", "evaluate", "exact_dp", "flexion_deg", "interpret", "joint_errors",
    "k_nearest", "path_cost_np", "positions_for_labels", "segment_vectors", "stage_row_minima",
    "swing_deg", "synthetic_walk", "to_kernel_layout", "torso_frame", "triple_costs", "two_depths",
    "walking_direction",
    "Batch", "batch_exact_dp", "pad_batch", "BoundedDPStats", "bounded_dp",
    "BvhJoints", "Keypoints", "load_bvh_joints", "mocap_sequence", "openpose_frames", "parse_bvh",
    "read_camera", "read_head_model", "read_openpose", "read_segments",
    "RefineError", "RefineResult", "SoftResult", "refine", "relax", "soft_value", "soft_value_from_points",
    "tree_positions", "CandidateSettings", "SearchSettings", "RefineSettings",
]
