"""Face owners of the rigid target on node numbers beyond the packed-key range."""

from __future__ import annotations

import numpy as np

from tetcontact.contact.surface import face_owners


def test_face_owners_beyond_the_packed_key_range():
    # n = 2**22 nodes: the packed key (lo n + mid) n + hi needs 66 bits; wrapped to int64
    # the corner sets {a, m, h} and {a + 2**20, m, h} get the same key. The second tet's
    # face must still be found in the second tet, not in the first.
    n = 2**22
    a, m, h = 5, 2**21, n - 1
    tets = np.array([[a, m, h, 7], [a + 2**20, m, h, 9]], dtype=np.int64)
    faces = np.array([[m, a + 2**20, h], [h, m, a], [7, a, m]], dtype=np.int64)
    owner, opposite = face_owners(tets, faces)
    assert owner.tolist() == [1, 0, 0]
    assert [int(tets[o, k]) for o, k in zip(owner, opposite, strict=True)] == [9, 7, h]
