"""The Panda hand geometry: frame convention, pad points, collision boxes, closing region."""

import numpy as np
import pytest

from ovgrasp_studio import gripper
from ovgrasp_studio.errors import InvalidInputError


def random_poses(k, seed=0):
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.normal(size=(k, 3, 3)))
    q *= np.sign(np.linalg.det(q))[:, None, None]          # proper rotations
    poses = np.tile(np.eye(4, dtype=np.float32), (k, 1, 1))
    poses[:, :3, :3] = q
    poses[:, :3, 3] = rng.uniform(-0.5, 0.5, size=(k, 3))
    return poses


def test_constants_follow_the_menagerie_hand():
    assert gripper.MAX_WIDTH == pytest.approx(0.08)
    assert gripper.TCP_Z == pytest.approx(0.1034)
    assert gripper.FINGER_JOINT_Z == pytest.approx(0.0584)
    # the pads are centred on the TCP along the approach axis
    assert (gripper.PAD_Z_MIN + gripper.PAD_Z_MAX) / 2 == pytest.approx(gripper.TCP_Z)


def test_finger_points_at_identity_lie_on_the_inner_pad_faces():
    pts = gripper.finger_surface_points(np.eye(4), width=0.06, points_per_finger=9)
    assert pts.shape == (1, 18, 3)
    left, right = pts[0, :9], pts[0, 9:]
    np.testing.assert_allclose(left[:, 1], 0.03, atol=1e-7)
    np.testing.assert_allclose(right[:, 1], -0.03, atol=1e-7)
    assert np.all(np.abs(pts[0, :, 0]) <= gripper.PAD_HALF_X + 1e-7)
    assert pts[0, :, 2].min() == pytest.approx(gripper.PAD_Z_MIN)
    assert pts[0, :, 2].max() == pytest.approx(gripper.PAD_Z_MAX)
    one = gripper.finger_surface_points(np.eye(4), points_per_finger=1)
    np.testing.assert_allclose(one[0], [[0, 0.04, gripper.TCP_Z], [0, -0.04, gripper.TCP_Z]], atol=1e-7)


def test_finger_points_move_rigidly_with_each_pose():
    poses = random_poses(5)
    pts = gripper.finger_surface_points(poses, width=0.08, points_per_finger=16)
    local = gripper.pad_points_local(0.08, 16)
    for k in range(5):
        expect = local @ poses[k, :3, :3].T + poses[k, :3, 3]
        np.testing.assert_allclose(pts[k], expect, atol=1e-6)
    # pairwise distances are those of the local layout: nothing is scaled or sheared
    d_world = np.linalg.norm(pts[2, :, None] - pts[2, None], axis=-1)
    d_local = np.linalg.norm(local[:, None] - local[None], axis=-1)
    np.testing.assert_allclose(d_world, d_local, atol=1e-6)


def test_tcp_and_pose_from_tcp_agree():
    pose = gripper.pose_from_tcp([0.1, 0.2, 0.3], approach=[0, 0, -2], closing=[1, 0, 0.3])
    assert pose.dtype == np.float32
    np.testing.assert_allclose(gripper.tcp_positions(pose)[0], [0.1, 0.2, 0.3], atol=1e-6)
    np.testing.assert_allclose(pose[:3, 2], [0, 0, -1], atol=1e-6)     # +z is the approach
    np.testing.assert_allclose(pose[:3, 1], [1, 0, 0], atol=1e-6)      # +y the closing axis, orthogonalised
    assert np.linalg.det(pose[:3, :3]) == pytest.approx(1.0, abs=1e-5)
    with pytest.raises(InvalidInputError):
        gripper.pose_from_tcp([0, 0, 0], approach=[0, 0, 1], closing=[0, 0, 3])


def test_points_in_hand_counts_palm_and_finger_points_not_the_gap():
    palm = [0.0, 0.05, 0.01]
    in_left_pad = [0.0, 0.045, gripper.TCP_Z]       # the left pad spans y 0.04..0.054 when fully open
    gap = [0.0, 0.0, gripper.TCP_Z]                  # between the pads: this is what gets grasped
    beyond = [0.0, 0.0, 0.2]
    pts = np.array([palm, in_left_pad, gap, beyond])
    mask = gripper.points_in_hand_mask(np.eye(4), pts, width=0.08)
    assert mask.tolist() == [[True, True, False, False]]
    assert gripper.points_in_hand(np.eye(4), pts, width=0.08).tolist() == [2]
    # closing to 3 cm moves the pad off that point; a margin grows every box
    assert gripper.points_in_hand(np.eye(4), pts, width=0.03).tolist() == [1]
    assert gripper.points_in_hand(np.eye(4), [[0.0, 0.0, 0.0675]], margin=0.0).tolist() == [0]
    assert gripper.points_in_hand(np.eye(4), [[0.0, 0.0, 0.0675]], margin=0.002).tolist() == [1]


def test_points_in_hand_is_vectorised_over_poses():
    pts = np.array([[0.0, 0.0, 0.01]])                # inside the palm at identity
    poses = np.tile(np.eye(4, dtype=np.float32), (3, 1, 1))
    poses[1, :3, 3] = [0.0, 0.0, 0.5]                  # hand moved away
    poses[2, :3, :3] = [[1, 0, 0], [0, -1, 0], [0, 0, -1]]   # flipped: palm now at z < 0
    poses[2, :3, 3] = [0.0, 0.0, 0.02]
    assert gripper.points_in_hand(poses, pts).tolist() == [1, 0, 1]
    # chunking over poses gives the same answer as one pass
    many = random_poses(50, seed=3)
    cloud = np.random.default_rng(1).uniform(-0.6, 0.6, size=(3000, 3))
    full = gripper.points_in_hand_mask(many, cloud)
    chunked = gripper._chunked(many, cloud, lambda local: gripper._inside_boxes(local, gripper.hand_boxes(), 0.0, np), chunk_points=7000)
    np.testing.assert_array_equal(full, chunked)


def test_closing_region():
    pts = np.array([[0.0, 0.0, gripper.TCP_Z], [0.0, 0.035, gripper.TCP_Z], [0.0, 0.0, 0.05], [0.02, 0.0, gripper.TCP_Z]])
    assert gripper.points_between_fingers(np.eye(4), pts, width=0.08).tolist() == [[True, True, False, False]]
    assert gripper.closing_region_points(np.eye(4), pts, width=0.04).tolist() == [1]


def test_boxes_are_symmetric_and_open_with_width():
    for width in (0.0, 0.05, 0.08):
        boxes = {b.name: b for b in gripper.hand_boxes(width)}
        assert set(boxes) == {"palm_base", "palm_top", "left_pad", "left_body", "right_pad", "right_body"}
        for part in ("pad", "body"):
            left, right = boxes[f"left_{part}"], boxes[f"right_{part}"]
            np.testing.assert_allclose(left.center * [1, -1, 1], right.center)
            np.testing.assert_allclose(left.half_extents, right.half_extents)
        inner = boxes["left_pad"].center[1] - boxes["left_pad"].half_extents[1]
        assert inner == pytest.approx(width / 2)


@pytest.mark.parametrize(
    "call",
    [
        lambda: gripper.finger_surface_points(np.eye(3)),
        lambda: gripper.finger_surface_points(np.full((4, 4), np.nan)),
        lambda: gripper.finger_surface_points(np.eye(4), points_per_finger=10),
        lambda: gripper.finger_surface_points(np.eye(4), width=0.1),
        lambda: gripper.points_in_hand(np.eye(4), np.zeros((5, 2))),
        lambda: gripper.points_in_hand(np.eye(4), [[np.inf, 0, 0]]),
    ],
)
def test_bad_input_is_rejected_clearly(call):
    with pytest.raises(InvalidInputError) as err:
        call()
    assert err.value.hint


def test_torch_tensors_give_the_numpy_answer():
    torch = pytest.importorskip("torch")
    poses = random_poses(4, seed=7)
    cloud = np.random.default_rng(2).uniform(-0.5, 0.5, size=(500, 3)).astype(np.float32)
    pts_t = gripper.finger_surface_points(torch.from_numpy(poses), width=0.05)
    assert isinstance(pts_t, torch.Tensor)
    np.testing.assert_allclose(pts_t.numpy(), gripper.finger_surface_points(poses, width=0.05), atol=1e-6)
    counts_t = gripper.points_in_hand(torch.from_numpy(poses), cloud)
    np.testing.assert_array_equal(counts_t.numpy(), gripper.points_in_hand(poses, cloud))
