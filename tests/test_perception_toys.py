"""The toy objects of the perception tests follow the object frame (support/toys.py)."""

import numpy as np

from support.toys import toy_box, toy_mug


def test_toys_follow_the_object_frame():
    for obj in (toy_mug(), toy_box()):
        lo, hi = obj.mesh.bounds
        assert abs(lo[2]) < 1e-9 and np.allclose(lo[:2], -hi[:2])
        assert set(np.unique(obj.face_part)) == {0, 1}
