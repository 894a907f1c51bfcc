"""Writers of the keypoint formats ``reconstruct`` reads, for tests: the same 2-D points as
OpenPose, COCO results, MMPose (one file or a folder) and MediaPipe JSON."""

import json

import numpy as np

from gaitjax._data.openpose import openpose_frames

#: people.POINTS index behind each COCO-17 keypoint (NCK and PEL are midpoints, not written).
COCO_FROM_POINTS = (14, 16, 15, 18, 17, 2, 1, 4, 3, 6, 5, 9, 8, 11, 10, 13, 12)
#: MediaPipe landmark index of each COCO-17 keypoint.
MEDIAPIPE_OF_COCO = (0, 2, 5, 7, 8, 11, 12, 13, 14, 15, 16, 23, 24, 25, 26, 27, 28)


def with_midpoints(joints2d, head2d):
    """The points with NCK the shoulders' midpoint and PEL the hips' (as COCO-17 readers make them)."""
    j, h = np.array(joints2d, dtype=np.float64), np.array(head2d, dtype=np.float64)
    j[:, 0] = 0.5 * (j[:, 2] + j[:, 1])
    j[:, 7] = 0.5 * (j[:, 9] + j[:, 8])
    h[:, 0] = j[:, 0]
    return j, h


def coco17(joints2d, head2d, conf=None):
    """``float[N, 17, 3]`` COCO-17 (u, v, confidence) of the points."""
    pts = np.concatenate([joints2d, head2d[:, 1:]], axis=1)
    c = np.ones(pts.shape[:2]) if conf is None else conf
    return np.concatenate([pts[:, COCO_FROM_POINTS], c[:, COCO_FROM_POINTS, None]], axis=-1)


def write_openpose(folder, joints2d, head2d, extra_people=None, order=None):
    """An OpenPose folder; ``extra_people[f]`` are further BODY_25 people of frame f, and
    ``order[f]`` the position of the walker in ``people[]``."""
    folder.mkdir(parents=True, exist_ok=True)
    for f, (name, text) in enumerate(openpose_frames(joints2d, head2d).items()):
        doc = json.loads(text)
        if extra_people is not None:
            people = list(extra_people[f])
            people.insert(order[f] if order is not None else 0, doc["people"][0])
            doc["people"] = people
        (folder / name).write_text(json.dumps(doc))
    return folder


def write_coco_results(path, joints2d, head2d, first_image_id=1):
    kp = coco17(joints2d, head2d)
    rows = [{"image_id": first_image_id + f, "category_id": 1, "keypoints": [float(v) for v in kp[f].ravel()],
             "score": 0.9} for f in range(len(kp))]
    path.write_text(json.dumps(rows))
    return path


def _instance(kp17, **extra):
    return {"keypoints": [[float(u), float(v)] for u, v in kp17[:, :2]],
            "keypoint_scores": [float(s) for s in kp17[:, 2]], "bbox": [[0, 0, 1, 1]], "bbox_score": 1.0, **extra}


def write_mmpose(path, joints2d, head2d):
    """One MMPose file (``instance_info``) or, when ``path`` has no suffix, a folder of per-image files."""
    kp = coco17(joints2d, head2d)
    if path.suffix:
        doc = {"meta_info": {"dataset_name": "coco"},
               "instance_info": [{"frame_id": f + 1, "instances": [_instance(kp[f])]} for f in range(len(kp))]}
        path.write_text(json.dumps(doc))
        return path
    path.mkdir(parents=True, exist_ok=True)
    for f in range(len(kp)):
        (path / f"img_{f}.json").write_text(json.dumps([_instance(kp[f])]))
    return path


def write_mediapipe(path, joints2d, head2d, image_size=None, feet2d=None):
    """MediaPipe landmarks as dicts; normalised by ``image_size`` (w, h) when given.  The feet
    (heels and foot indices) are ``feet2d [N, 4, 2]`` (``FOOT_POINTS``) where given, else unseen."""
    from gaitjax._data.mediapipe import FOOT_LANDMARKS
    kp = coco17(joints2d, head2d)
    lm = np.zeros((len(kp), 33, 3))
    lm[:, :, :2] = kp[:, :1, :2]                       # the landmarks not read sit on the nose
    lm[:, :, 2] = 0.5
    lm[:, list(FOOT_LANDMARKS), 2] = 0.0
    if feet2d is not None:
        lm[:, list(FOOT_LANDMARKS), :2] = feet2d
        lm[:, list(FOOT_LANDMARKS), 2] = 1.0
    lm[:, list(MEDIAPIPE_OF_COCO)] = kp
    scale = np.ones(2) if image_size is None else np.asarray(image_size, dtype=np.float64)
    frames = [[{"x": float(x / scale[0]), "y": float(y / scale[1]), "z": 0.0, "visibility": float(c)}
               for x, y, c in lm[f]] for f in range(len(lm))]
    path.write_text(json.dumps(frames))
    return path
