"""Helpers for the real-browser viewer tests: find chromium, classify pixels, project points."""

from __future__ import annotations

import os
import shutil
import threading

import numpy as np

def chromium() -> str | None:
    """Path of Debian's chromium binary, or None."""
    return shutil.which("chromium") or ("/usr/bin/chromium" if os.path.exists("/usr/bin/chromium")
                                        else None)


def orange_mask(img: np.ndarray) -> np.ndarray:
    """Pixels of the robot's ABB orange under the scene's lighting, (H, W) bool.

    The top-left corner (viser's "software WebGL" notice has an orange stripe) is excluded.
    """
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    mask = (r > 120) & (r - g > 50) & (r - b > 80)
    mask[:170, :330] = False
    return mask


class CameraSpy:
    """Records clients that connect and the last camera each one reports."""

    def __init__(self, server):
        self.lock = threading.Lock()
        self.connected = 0
        self.camera = None
        server.on_client_connect(self._connect)

    def _connect(self, client) -> None:
        with self.lock:
            self.connected += 1

        @client.camera.on_update
        def _(cam):
            with self.lock:
                self.camera = dict(position=np.array(cam.position), wxyz=np.array(cam.wxyz),
                                   fov=float(cam.fov), width=int(cam.image_width),
                                   height=int(cam.image_height))


def project(camera: dict, points: np.ndarray) -> np.ndarray:
    """Pixel coordinates ``(N, 2)`` of world points ``(N, 3)`` seen by a viser client camera.

    viser's camera pose is ``P_world = R·p_camera + t`` in the OpenCV convention
    (x right, y down, z forward); ``fov`` is vertical. Pinhole:
    ``u = f·x/z + W/2``, ``v = f·y/z + H/2``, ``f = (H/2)/tan(fov/2)``.
    """
    from robolang.viewer.geometry import quat_to_matrix

    R = quat_to_matrix(camera["wxyz"])
    pc = (np.asarray(points) - camera["position"]) @ R      # R^T (p - t), row-wise
    W, H = camera["width"], camera["height"]
    f = 0.5 * H / np.tan(0.5 * camera["fov"])
    return np.stack([f * pc[:, 0] / pc[:, 2] + W / 2, f * pc[:, 1] / pc[:, 2] + H / 2], axis=1)


def orange_near(mask: np.ndarray, uv: np.ndarray, radius: int = 6) -> np.ndarray:
    """For each pixel position ``(N, 2)``: is there an orange pixel within ``radius``?"""
    out = []
    H, W = mask.shape
    for u, v in np.round(uv).astype(int):
        if not (0 <= u < W and 0 <= v < H):
            out.append(False)
            continue
        out.append(bool(mask[max(v - radius, 0): v + radius + 1,
                             max(u - radius, 0): u + radius + 1].any()))
    return np.array(out)


def red_mask(img: np.ndarray) -> np.ndarray:
    """Pixels of the viewer's red of a link in collision (``cellview.RED``, 230 20 20) under
    the scene's lighting, (H, W) bool: red far above green and blue, green and blue alike
    (ABB orange has green far above blue, the obstacles' brown has both high)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    mask = (r > 110) & (g < 0.45 * r) & (b < 0.45 * r) & (np.abs(g - b) < 35)
    mask[:170, :330] = False
    return mask
