"""``Arm.link_positions`` (the web app's stick figure) against the compiled forward kinematics.

Oracle: the arm cut after each segment of the chain is an arm of its own whose
tip (the compiled FK) must be that link's origin.
"""

from __future__ import annotations

import numpy as np
import pytest
from assocvae.robot import Arm, Chain


def test_every_link_origin_is_the_tip_of_the_chain_cut_there():
    arm = Arm.baxter_right()
    q = arm.random_configurations(20, seed=3)
    pts = arm.link_positions(q)
    segs = arm.chain.segments
    assert pts.shape == (20, len(segs) + 2, 3)
    np.testing.assert_array_equal(pts[:, 0], 0.0)
    np.testing.assert_allclose(pts[:, -1], arm.position(q), atol=1e-12)
    checked = 0
    for k in range(1, len(segs) + 1):
        n_rev = sum(s.revolute for s in segs[:k])
        if n_rev == 0:
            continue
        cut = Arm(Chain(arm.chain.robot_name, arm.base_link, segs[k - 1].child, segs[:k]))
        np.testing.assert_allclose(pts[:, k], cut.position(q[:, :n_rev]), atol=1e-12, err_msg=segs[k - 1].name)
        checked += 1
    assert checked >= 7
    # one configuration gives one figure; a moved joint moves the links after it only
    one = arm.link_positions(q[0])
    np.testing.assert_array_equal(one, pts[0])
    q2 = q[0].copy()
    q2[3] += 0.3
    moved = np.linalg.norm(arm.link_positions(q2) - one, axis=1) > 1e-9
    joint3_link = 1 + [i for i, s in enumerate(segs) if s.revolute][3]  # the origin of joint 3's child frame
    assert not moved[: joint3_link + 1].any() and moved[-1]


def test_link_positions_refuses_bad_q():
    arm = Arm.baxter_right()
    with pytest.raises(ValueError, match="q"):
        arm.link_positions(np.zeros(6))
    with pytest.raises(ValueError, match="q"):
        arm.link_positions(np.full(7, np.nan))
