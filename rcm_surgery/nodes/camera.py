"""camera: the simulated 720p webcam (paper Fig. 5: 1280x720, 30 fps) on simulated time.

Keeps its own copy of the MuJoCo world, posed from /lwr/joint_states, and renders it headless
(EGL) whenever a state's stamp crosses the next frame time (``rate_hz`` of sim time).
Publishes /camera/image_raw (sensor_msgs/Image rgb8, stamped with the state's stamp, frame
``webcam_optical``) and /camera/camera_info (true intrinsics, plumb_bob, zero distortion,
REP-104 optical frame). It never slows the control loop: it is not a lockstep input of the
driver, it subscribes best effort with a queue of one and renders the newest state it has,
skipping frames when rendering falls behind simulated time. Without subscribers it does not
render. Images and camera_info are transient local (a late subscriber gets the last frame).

Test hook ``occluder`` (none | third | full): an opaque plate over part of / the whole board
in this camera's world, a real scene change seen by the detector.
"""

from __future__ import annotations

import array
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, Image, JointState

from rcm_surgery.nodes.common import ParameterSpec, ValidatedParameters, spin_nodes, stamp_ns
from rcm_surgery.nodes.vision import IMAGE_QOS
from rcm_surgery.sim.scene import load_scene
from rcm_surgery.sim.world import build_world
from rcm_surgery.vision.render import OCCLUDERS, SceneRenderer

# The newest state only: the camera must never queue up behind the control loop.
STATE_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST)


def _one_of(options: tuple[str, ...]):
    def check(value: str, _: dict) -> str | None:
        return None if value in options else f"expected one of {list(options)}, got {value!r}"

    return check


def _parameters() -> tuple[ParameterSpec, ...]:
    width, height = load_scene().camera_resolution
    return (
        ParameterSpec("width", width, "image width (px)", low=64, high=4096, read_only=True),
        ParameterSpec("height", height, "image height (px)", low=48, high=4096, read_only=True),
        ParameterSpec("rate_hz", 30.0, "frames per second of simulated time", low=0.1, high=240.0),
        ParameterSpec(
            "occluder", "none", "test hook: opaque plate over the board: none | third | full", check=_one_of(OCCLUDERS)
        ),
        ParameterSpec("frame_id", "webcam_optical", "optical frame of the images (REP-104)", read_only=True),
        ParameterSpec("diagnostics_period", 1.0, "sim s between /diagnostics messages", low=0.01, high=600.0),
    )


class CameraNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("camera", **kwargs)
        self.params = ValidatedParameters(self, _parameters(), self._on_parameters)
        p = self.params
        self.world = build_world("ideal")  # kinematics and appearance only
        self.renderer = SceneRenderer(self.world, p["width"], p["height"])
        self.renderer.set_occluder(p["occluder"])
        self.qpos_names = list(self.world.joint_names)
        self.frame_index: int | None = None
        self.frames = 0
        self.skipped = 0
        self.render_seconds = 0.0
        self.publish_seconds = 0.0
        self._last_diagnostics_ns: int | None = None
        self.info = self._camera_info()
        self.pub_image = self.create_publisher(Image, "/camera/image_raw", IMAGE_QOS)
        self.pub_info = self.create_publisher(CameraInfo, "/camera/camera_info", IMAGE_QOS)
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(JointState, "/lwr/joint_states", self._on_state, STATE_QOS)
        self.get_logger().info(
            f"{p['width']}x{p['height']} at {p['rate_hz']} Hz of sim time, occluder {p['occluder']}, "
            f"fx = {self.renderer.camera.matrix[0, 0]:.2f} px"
        )

    def _on_parameters(self, changed: dict[str, Any]) -> None:
        if "occluder" in changed:
            self.renderer.set_occluder(changed["occluder"])
            self.get_logger().info(f"occluder {changed['occluder']}")
        if "rate_hz" in changed:
            self.frame_index = None

    def _camera_info(self) -> CameraInfo:
        camera = self.renderer.camera
        k = camera.matrix
        info = CameraInfo(width=camera.width, height=camera.height, distortion_model="plumb_bob")
        info.header.frame_id = self.params["frame_id"]
        info.d = [0.0] * 5
        info.k = k.ravel().tolist()
        info.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        info.p = [k[0, 0], 0.0, k[0, 2], 0.0, 0.0, k[1, 1], k[1, 2], 0.0, 0.0, 0.0, 1.0, 0.0]
        return info

    def _on_state(self, msg: JointState) -> None:
        stamp = stamp_ns(msg.header.stamp)
        index = int(stamp * self.params["rate_hz"] // 1_000_000_000)  # frame k is due at k / rate_hz
        if self.frame_index is not None and index <= self.frame_index:
            if index < self.frame_index - 1:  # time went backwards: a new run
                self.frame_index = None
            return
        if list(msg.name) != self.qpos_names or len(msg.position) != len(self.qpos_names):
            self.get_logger().error("joint state ignored: unexpected joint names", throttle_duration_sec=5.0)
            return
        if self.pub_image.get_subscription_count() == 0:
            return  # nobody looks: no rendering (the frame stays due, a late subscriber gets it)
        if self.frame_index is not None:
            self.skipped += index - self.frame_index - 1
        self.frame_index = index
        start = time.perf_counter()
        pixels = self.renderer.render(msg.position)
        rendered = time.perf_counter()
        camera = self.renderer.camera
        image = Image(height=camera.height, width=camera.width, encoding="rgb8", is_bigendian=0, step=camera.width * 3)
        image.header.stamp = msg.header.stamp
        image.header.frame_id = self.params["frame_id"]
        data = array.array("B")
        data.frombytes(pixels.tobytes())
        image.data = data
        self.info.header.stamp = msg.header.stamp
        self.pub_image.publish(image)
        self.pub_info.publish(self.info)
        self.frames += 1
        self.render_seconds += rendered - start
        self.publish_seconds += time.perf_counter() - rendered
        self._diagnostics(stamp, msg)

    def _diagnostics(self, stamp: int, msg: JointState) -> None:
        period = self.params["diagnostics_period"] * 1e9
        if self._last_diagnostics_ns is not None and stamp - self._last_diagnostics_ns < period:
            return
        self._last_diagnostics_ns = stamp
        array_msg = DiagnosticArray()
        array_msg.header.stamp = msg.header.stamp
        status = DiagnosticStatus(name="camera: render", hardware_id="webcam_sim", level=DiagnosticStatus.OK)
        frames = max(self.frames, 1)
        status.message = f"{self.frames} frames, {self.skipped} skipped"
        status.values = [
            KeyValue(key=k, value=v)
            for k, v in (
                ("frames", str(self.frames)),
                ("skipped_frames", str(self.skipped)),
                ("render_ms_mean", f"{self.render_seconds / frames * 1e3:.2f}"),
                ("publish_ms_mean", f"{self.publish_seconds / frames * 1e3:.2f}"),
                ("occluder", self.renderer.occluder),
            )
        ]
        array_msg.status.append(status)
        self.pub_diagnostics.publish(array_msg)

    def close(self) -> None:
        if self.frames:
            self.get_logger().info(
                f"{self.frames} frames ({self.skipped} skipped), "
                f"render {self.render_seconds / self.frames * 1e3:.1f} ms, "
                f"publish {self.publish_seconds / self.frames * 1e3:.1f} ms per frame"
            )
        self.renderer.close()


def main(args: list[str] | None = None) -> int:
    return spin_nodes([CameraNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
