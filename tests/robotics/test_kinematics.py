import numpy as np

from npml.datasets import make_wam_kinematics
from npml.robotics import BarrettWAM


def test_zero_posture_is_the_straight_up_arm():
    # At q = 0 the WAM points straight up: the offsets of joints 3 and 4 cancel and the
    # flange sits at 0.55 + 0.30 + 0.0609 m above the shoulder.
    x = BarrettWAM().forward_kinematics(np.zeros(7))[0]
    np.testing.assert_allclose(x, [0.0, 0.0, 0.55 + 0.30 + 0.0609], atol=1e-12)


def test_link_lengths_are_preserved_under_any_posture(rng):
    wam = BarrettWAM()
    q = rng.uniform(wam.joint_limits[:, 0], wam.joint_limits[:, 1], size=(50, 7))
    T = wam.link_transforms(q)
    # Rotations stay orthonormal.
    R = T[:, :, :3, :3]
    np.testing.assert_allclose(
        R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12
    )
    # Shoulder-to-elbow distance is fixed by the DH lengths: sqrt(0.55^2 + 0.045^2).
    elbow = T[:, 2, :3, 3]
    np.testing.assert_allclose(np.linalg.norm(elbow, axis=1), np.hypot(0.55, 0.045))
    # Base rotation by q1 rotates the end effector about z.
    q2 = q.copy()
    q2[:, 0] += 0.3
    a, b = wam.forward_kinematics(q), wam.forward_kinematics(q2)
    np.testing.assert_allclose(np.linalg.norm(a[:, :2], axis=1), np.linalg.norm(b[:, :2], axis=1))
    np.testing.assert_allclose(a[:, 2], b[:, 2])


def test_wam_data_set():
    d = make_wam_kinematics(200, random_state=0)
    assert d.data.shape == (200, 4) and d.target.shape == (200, 3)
    assert np.abs(d.target).max() < 1000.0 * (0.55 + 0.30 + 0.0609 + 0.05)
