"""From image points to the root: the head pose (perspective-n-point, ``headpose``) gives the
neck in 3-D; ``root`` slides it along its ray to fit the rigid torso."""
