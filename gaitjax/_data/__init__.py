"""Where observations come from and go to: the synthetic walker (``walker``), BVH motion capture
(``bvh``) seen by a virtual camera (``mocap``), OpenPose BODY_25 keypoints (``openpose``)."""
