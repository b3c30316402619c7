"""Calibration views from the simulated head camera: a printed ChArUco (or chess) board in PyBullet.

The board is a textured, visual-only quad (no collision: it never touches the robot) placed at
chosen poses in front of the standing robot's head; each view is ``SimRobot.stereo_images()``, the
same render (supersampling, sensor noise) the missions see. So ``mission calibrate`` can be checked
against the camera the simulation really has (docs/calibration.md).

Board frame: origin at the centre of the printed face, x to the right of the printed image, y up,
z out of the face (like the markers of :mod:`aerohumanoid.worlds.markers`).
"""

from __future__ import annotations

import cv2
import numpy as np
import pybullet as p

from aerohumanoid.worlds.markers import textured_quad  # the same textured unit quad as the markers


def charuco_image(squares: tuple[int, int], dictionary: str, marker_ratio: float, square_px: int = 128,
                  margin_px: int = 64) -> np.ndarray:
    """(H, W, 3) uint8 RGB print of a ChArUco board of ``squares`` (columns, rows), markers
    ``marker_ratio`` of a square, with a white margin of ``margin_px``; OpenCV draws it."""
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    board = cv2.aruco.CharucoBoard(squares, 1.0, marker_ratio, d)
    w, h = squares[0] * square_px, squares[1] * square_px
    img = board.generateImage((w, h), marginSize=0, borderBits=1)
    img = cv2.copyMakeBorder(img, margin_px, margin_px, margin_px, margin_px, cv2.BORDER_CONSTANT, value=255)
    return cv2.cvtColor(img, cv2.COLOR_GRAY2RGB)


def chessboard_image(squares: tuple[int, int], square_px: int = 128, margin_px: int = 64) -> np.ndarray:
    """(H, W, 3) uint8 RGB print of a chessboard of ``squares`` (columns, rows), top-left square black."""
    cols, rows = squares
    cells = (np.add.outer(np.arange(rows), np.arange(cols)) % 2).astype(np.uint8) * 255
    img = np.kron(cells, np.ones((square_px, square_px), np.uint8))
    img = cv2.copyMakeBorder(img, margin_px, margin_px, margin_px, margin_px, cv2.BORDER_CONSTANT, value=255)
    return cv2.cvtColor(img, cv2.COLOR_GRAY2RGB)


def add_board(client_id: int, image: np.ndarray, width: float, height: float) -> int:
    """Body id of a static, visual-only board ``width`` × ``height`` m printed with ``image`` (RGB)."""
    return textured_quad(client_id, image, width, height, (0.0, 0.0, -10.0))


def _quaternion(r: np.ndarray) -> list[float]:
    """(x, y, z, w) of a rotation matrix (3, 3)."""
    w = np.sqrt(max(0.0, 1.0 + r[0, 0] + r[1, 1] + r[2, 2])) / 2.0
    x = np.copysign(np.sqrt(max(0.0, 1.0 + r[0, 0] - r[1, 1] - r[2, 2])) / 2.0, r[2, 1] - r[1, 2])
    y = np.copysign(np.sqrt(max(0.0, 1.0 - r[0, 0] + r[1, 1] - r[2, 2])) / 2.0, r[0, 2] - r[2, 0])
    z = np.copysign(np.sqrt(max(0.0, 1.0 - r[0, 0] - r[1, 1] + r[2, 2])) / 2.0, r[1, 0] - r[0, 1])
    q = np.array([x, y, z, w])
    return (q / np.linalg.norm(q)).tolist()


def place(client_id: int, body: int, T_world_board: np.ndarray) -> None:  # noqa: N803
    """Move the board to the pose ``T_world_board`` (4, 4) (a prop, not the robot)."""
    p.resetBasePositionAndOrientation(body, T_world_board[:3, 3].tolist(), _quaternion(T_world_board[:3, :3]),
                                      physicsClientId=client_id)


def head_camera_pose(robot: object) -> np.ndarray:
    """(4, 4) true pose of the left head camera (OpenCV axes) of a ``SimRobot``, as rendered."""
    st = p.getLinkState(robot.body.id, robot.body.link_index["head"], computeForwardKinematics=True,  # type: ignore[attr-defined]
                        physicsClientId=robot.client)  # type: ignore[attr-defined]
    t = np.eye(4)
    t[:3, :3] = np.array(p.getMatrixFromQuaternion(st[5])).reshape(3, 3)
    t[:3, 3] = st[4]
    return t @ robot.model.camera_in_head()  # type: ignore[attr-defined]


def board_poses(T_world_cam: np.ndarray, k: np.ndarray, image_size: tuple[int, int], n: int,  # noqa: N803
                rng: np.random.Generator, distance: tuple[float, float] = (0.3, 0.6),
                tilt: float = 0.8, spread: float = 0.35) -> list[np.ndarray]:
    """``n`` board poses (4, 4) in the world in front of the camera ``T_world_cam`` (intrinsics
    ``k`` at ``image_size``): the board centre on the ray through a random pixel (within
    ``spread`` of the image size from the centre), ``distance`` m away, its face towards the camera
    and tilted up to ``tilt`` rad about two axes, rolled up to ±0.3 rad.

    The defaults (boards near and steeply tilted, over most of the image) pin the principal point
    best: measured with 15 ChArUco views, principal point within 1.1 px with the full distortion
    model, against 2.5 px for boards farther (0.35–0.7 m), flatter (0.7 rad) and more central.
    """
    w, h = image_size
    out = []
    for _ in range(n):
        u = w / 2 + rng.uniform(-spread, spread) * w
        v = h / 2 + rng.uniform(-spread, spread) * h
        ray = np.linalg.solve(k, [u, v, 1.0])
        centre_cam = ray / ray[2] * rng.uniform(*distance)
        # face the camera: board z towards the camera, board y up in the image
        r = np.diag([1.0, -1.0, -1.0])
        tilt_r = cv2.Rodrigues(np.array([rng.uniform(-tilt, tilt), rng.uniform(-tilt, tilt),
                                         rng.uniform(-0.3, 0.3)]))[0]
        t_cam_board = np.eye(4)
        t_cam_board[:3, :3] = r @ tilt_r
        t_cam_board[:3, 3] = centre_cam
        out.append(T_world_cam @ t_cam_board)
    return out


def board_corners_world(client_id: int, body: int, width: float, height: float) -> np.ndarray:
    """(4, 3) m, world corners of the board quad (for ``SimRobot.render_regions``)."""
    pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=client_id)
    r = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
    w, h = width / 2, height / 2
    local = np.array([[-w, h, 0.0], [w, h, 0.0], [w, -h, 0.0], [-w, -h, 0.0]])
    return local @ r.T + np.asarray(pos)


class CalibrationRig:
    """A printed board in front of a ``SimRobot``'s head and the stereo views of it.

    ``image`` (RGB) is printed ``width`` × ``height`` m (margins included). :meth:`views` places the
    board at each pose and takes ``robot.stereo_images()``, supersampling only around the board
    (the rest of the frame is background the calibration never looks at).
    """

    def __init__(self, robot: object, image: np.ndarray, width: float, height: float) -> None:
        self.robot = robot
        self.client = robot.client  # type: ignore[attr-defined]
        self.width, self.height = width, height
        self.body = add_board(self.client, image, width, height)

    def camera_pose(self) -> np.ndarray:
        """(4, 4) the left head camera's true pose."""
        return head_camera_pose(self.robot)

    def views(self, poses: list[np.ndarray]) -> list[tuple[np.ndarray, np.ndarray]]:
        """(left, right) RGB images with the board at each world pose (4, 4)."""
        regions = self.robot.render_regions  # type: ignore[attr-defined]
        out = []
        for pose in poses:
            place(self.client, self.body, pose)
            regions.append(board_corners_world(self.client, self.body, self.width, self.height))
            try:
                out.append(self.robot.stereo_images())  # type: ignore[attr-defined]
            finally:
                regions.pop()
        place(self.client, self.body, _away())
        return out


def _away() -> np.ndarray:
    t = np.eye(4)
    t[2, 3] = -10.0  # under the floor, out of every view
    return t


__all__ = ["CalibrationRig", "add_board", "board_corners_world", "board_poses", "charuco_image", "chessboard_image",
           "head_camera_pose", "place"]
