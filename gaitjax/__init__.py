"""gaitjax: knowledge-guided 3-D gait from one camera (Chen & Lee 1992) in JAX."""

from ._body import (
    D, F, JOINTS, LABELLED_JOINTS, R, SEGMENT_NAMES, SEGMENTS, TREE_EDGES,
    BodyModel, HeadModel, segment_vectors,
)
from ._camera import Camera
from ._errors import InputError, NoCandidateError, NoPathError

__version__ = "0.1.0"
