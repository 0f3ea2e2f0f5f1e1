"""The in-process viser server behind the FastAPI server, and each viewer's own 3D hand.

viser's websocket server has no authentication, so it is bound to 127.0.0.1 on a free port and
its port is never exposed: browsers reach it only through `WS /viewer/{id}/ws` (routes.py),
which checks the caller's right to the session before proxying. Anything that can open a
connection on the machine's loopback interface could reach it; nothing from outside can.

Which session a new viser client belongs to: the proxy connects upstream with a one-time
`?viewer=<nonce>` it registered with `expect()`; viser creates the ClientHandle when that
connection sends its first camera message, and `_connected` reads the nonce from the
connection's request path and hands the handle to the waiting proxy.
"""

from __future__ import annotations

import asyncio
import logging
import secrets
import socket
import threading
from dataclasses import dataclass, field
from urllib.parse import parse_qs, urlsplit

import numpy as np
import viser

from server.viewer.hand import (
    JOINT_NAMES,
    THUMB_BONES,
    HandGeometry,
    joint_quaternions,
    thumb_quaternion,
)

log = logging.getLogger("maghand.viewer")
HOST = "127.0.0.1"  # never anything else: viser has no authentication
SKIN, KNUCKLE = (224, 186, 160), (206, 160, 134)
MAGNET, SENSOR = (50, 60, 200), (40, 160, 60)
#: the palm's colour while the poses are disturbed (a magnetic disturbance), and its label
DISTURBED = (231, 111, 81)
DISTURBED_LABEL = "magnetic disturbance: these poses are not to be trusted"
#: radii of the proximal, intermediate and distal segments (m)
BONE_RADII = (0.0085, 0.0075, 0.0068)
#: rotates a viser cylinder's own axis (z) onto its frame's +x: R_y(90°)
CYLINDER_ALONG_X = (float(np.cos(np.pi / 4)), 0.0, float(np.sin(np.pi / 4)), 0.0)
#: the initial camera, from the hand's centre (m): high above the back of the hand, a little
#: behind the wrist: the four fingers lie side by side, pointing up the view (none hides
#: another), and a flexed finger still shows in front of the knuckles (a lower camera behind
#: the wrist loses it behind the back of the hand; one from the side loses the others)
CAMERA_OFFSET = np.array([-0.1, -0.015, 0.22])
#: the camera's vertical field of view: viser's 75° shows the hand small in a 380 px frame
CAMERA_FOV = np.radians(50.0)
#: the environment map's brightness (viser's default is 1)
ENVIRONMENT_INTENSITY = 0.35
#: the sensor labels: smaller than viser's default, so neighbours 18 mm apart do not overlap
LABEL_SCALE = 0.6
#: the centre of a typical hand in the hand frame (m): the palm's front, between the knuckles
TYPICAL_CENTRE = (0.025, 0.0, -0.015)


def _free_port(avoid: int = 0) -> int:
    """A free loopback port other than `avoid`: the server's own port is not bound yet while
    its startup starts the viewer, so the kernel may offer it (seen in CI: the server then
    could not bind)."""
    while True:
        with socket.socket() as s:
            s.bind((HOST, 0))
            port = int(s.getsockname()[1])
        if port != avoid:
            return port


#: what the 3D view says while the glove is lost (viser's own badge says "Connected": that is
#: the 3D view's link to the server, not the glove's)
LOST_TITLE = "Device lost"
LOST_BODY = "The glove's link dropped: the hand shows its last pose until the glove is back."


@dataclass
class HandScene:
    """One client's hand: its joint frames by finger, in JOINT_NAMES order; the notice shown
    while the device is lost; its palm and the label that say the poses are disturbed."""

    client: viser.ClientHandle
    joints: dict[str, list[viser.FrameHandle]] = field(default_factory=dict)
    lost: viser.NotificationHandle | None = None
    palm: viser.BoxHandle | None = None
    warning: viser.LabelHandle | None = None
    disturbed: bool = False

    def device_lost(self, lost: bool) -> None:
        """Show (or take away) the red "Device lost" notice in the view."""
        if lost and self.lost is None:
            self.lost = self.client.add_notification(LOST_TITLE, LOST_BODY,
                                                     with_close_button=False, color="red")
        elif not lost and self.lost is not None:
            self.lost.remove()
            self.lost = None

    def show(self, fingers: dict[str, np.ndarray], disturbed: bool = False) -> None:
        """Set the joints of the fingers given as (4,) degrees θ_MCP, θ_PIP, θ_DIP, φ_MCP;
        `disturbed`: the pose is (the palm turns DISTURBED and the label shows)."""
        with self.client.atomic():
            if disturbed != self.disturbed:
                self.disturbed = disturbed
                if self.palm is not None:
                    self.palm.color = DISTURBED if disturbed else SKIN
                if self.warning is not None:
                    self.warning.visible = disturbed
            for name, angles in fingers.items():
                frames = self.joints.get(name)
                if frames is None:
                    continue
                for frame, q in zip(frames, joint_quaternions(angles), strict=True):
                    frame.wxyz = q


def _segment(scene: viser.SceneApi, name: str, length: float, radius: float) -> None:
    """A finger segment along its frame's +x: a rounded rod and the joint's knuckle."""
    scene.add_cylinder(f"{name}/bone", radius=radius, height=length, color=SKIN,
                       position=(length / 2, 0.0, 0.0), wxyz=CYLINDER_ALONG_X)
    scene.add_icosphere(f"{name}/knuckle", radius=radius * 1.15, color=KNUCKLE)


def build_scene(client: viser.ClientHandle, hand: HandGeometry) -> HandScene:
    """Palm, fingers (a frame, a rod and a knuckle per segment), static thumb, magnets,
    sensors and the camera, for this one client."""
    scene = client.scene
    scene.set_up_direction("+z")
    # seen from above, viser's default environment map (a bright ceiling) washes the back of
    # the hand out to white: the same map, dimmer. (No map at all, hdri=None, kept headless
    # Chromium's software WebGL so busy that the page around the view stopped answering.)
    scene.configure_environment_map("warehouse", environment_intensity=ENVIRONMENT_INTENSITY)
    palm = scene.add_box("/hand/palm", color=SKIN, dimensions=hand.palm_size,
                         position=hand.palm_centre, opacity=0.9)
    x, y, z = hand.palm_centre
    warning = scene.add_label("/hand/disturbance", DISTURBED_LABEL, position=(x, y, z + 0.04))
    warning.visible = False
    out = HandScene(client, palm=palm, warning=warning)
    for f in hand.fingers:
        parent, frames = f"/hand/{f.name}", []
        position: tuple[float, float, float] = f.mcp
        for joint, length, radius in zip(JOINT_NAMES, f.bones, BONE_RADII, strict=True):
            parent = f"{parent}/{joint}"
            frames.append(scene.add_frame(parent, position=position, show_axes=False))
            _segment(scene, parent, length, radius)
            position = (length, 0.0, 0.0)
        if f.has_magnet:
            along, lateral, dorsal = f.magnet_offset
            scene.add_cylinder(f"{parent}/magnet", radius=hand.magnet_diameter / 2,
                               height=hand.magnet_length, color=MAGNET,
                               position=(f.bones[2] + along, lateral, dorsal),
                               wxyz=CYLINDER_ALONG_X)
        out.joints[f.name] = frames
    parent, position = "/hand/thumb", hand.thumb_base
    for i, length in enumerate(THUMB_BONES):
        parent = f"{parent}/{JOINT_NAMES[i]}"
        wxyz = tuple(thumb_quaternion(hand.thumb_side)) if i == 0 else (1.0, 0.0, 0.0, 0.0)
        scene.add_frame(parent, position=position, wxyz=wxyz, show_axes=False)
        _segment(scene, parent, length, BONE_RADII[0] * 1.1)
        position = (length, 0.0, 0.0)
    rows_x = float(np.mean([pos[0] for _, pos in hand.sensors])) if hand.sensors else 0.0
    for sensor_id, pos in hand.sensors:
        scene.add_box(f"/bracket/{sensor_id}", color=SENSOR, position=pos,
                      dimensions=(0.008, 0.008, 0.003))
        # a row nearer the fingers labels above its sensors on screen, the row behind below
        front = pos[0] >= rows_x
        scene.add_label(f"/bracket/{sensor_id}/label", sensor_id,
                        position=(0.004 if front else -0.004, 0.0, 0.003),
                        font_screen_scale=LABEL_SCALE,
                        anchor="bottom-center" if front else "top-center")
    centre = np.array(hand.palm_centre) + np.array([0.04, 0.0, 0.0])
    client.camera.fov = float(CAMERA_FOV)
    # viser moves look_at with the position (the view direction is kept), so the position
    # goes first and look_at after it turns the camera onto the hand
    client.camera.position = tuple(centre + CAMERA_OFFSET)
    client.camera.look_at = tuple(centre)
    return out


class ViewerBridge:
    """The ViserServer (loopback only) and the proxies waiting for their client handles."""

    def __init__(self) -> None:
        self.server: viser.ViserServer | None = None
        self.port = 0
        self._lock = threading.Lock()
        self._waiting: dict[str, tuple[asyncio.AbstractEventLoop,
                                       asyncio.Future[viser.ClientHandle]]] = {}

    def start(self, avoid_port: int = 0) -> None:
        """Start viser on a free loopback port other than avoid_port (the server's own)."""
        self.port = _free_port(avoid_port)
        self.server = viser.ViserServer(host=HOST, port=self.port, verbose=False)
        self.port = self.server.get_port()
        # no share button: viser's share opens a public tunnel, which must never exist here;
        # a small panel leaves the embedded view to the hand
        self.server.gui.configure_theme(control_width="small", show_logo=False,
                                        show_share_button=False)
        self.server.gui.main_panel.minimize()
        # where a new client's camera starts and "Reset View" returns: a typical hand (the
        # sessions' own rigs differ by millimetres); build_scene then centres on its rig
        camera = self.server.initial_camera
        camera.up = (0.0, 0.0, 1.0)
        camera.fov = float(CAMERA_FOV)
        camera.look_at = TYPICAL_CENTRE
        camera.position = tuple(np.array(TYPICAL_CENTRE) + CAMERA_OFFSET)
        self.server.on_client_connect(self._connected)

    def stop(self) -> None:
        if self.server is not None:
            self.server.stop()
            self.server = None

    def expect(self) -> tuple[str, asyncio.Future[viser.ClientHandle]]:
        """A nonce for a new upstream connection and the future its ClientHandle will fill."""
        nonce = secrets.token_urlsafe(16)
        future: asyncio.Future[viser.ClientHandle] = asyncio.get_running_loop().create_future()
        with self._lock:
            self._waiting[nonce] = (asyncio.get_running_loop(), future)
        return nonce, future

    def forget(self, nonce: str) -> None:
        with self._lock:
            self._waiting.pop(nonce, None)

    def upstream_url(self, nonce: str) -> str:
        return f"ws://{HOST}:{self.port}/?viewer={nonce}"

    def _connected(self, client: viser.ClientHandle) -> None:
        """viser's connect callback (its thread pool): route the handle to its proxy."""
        nonce = self._nonce_of(client)
        with self._lock:
            waiting = self._waiting.pop(nonce, None) if nonce else None
        if waiting is None:
            log.warning("viser client %d did not come through the proxy: ignored",
                        client.client_id)
            return
        loop, future = waiting

        def settle() -> None:
            if not future.done():
                future.set_result(client)
        loop.call_soon_threadsafe(settle)

    def _nonce_of(self, client: viser.ClientHandle) -> str | None:
        """The `viewer` query parameter of the client's upstream request. viser has no public
        accessor for a client's connection, so this reads its websocket server's live
        connections: there from viser 1.1.0, hence pyproject.toml's `viser>=1.1,<2`;
        tests/server/viewer/test_bridge_client.py fails when a viser lacks them."""
        assert self.server is not None
        connections = getattr(self.server._websock_server, "_live_connections", None)
        if connections is None:
            log.error("viser %s has no table of live connections: no 3D viewer can be "
                      "matched to its session (pyproject.toml needs viser>=1.1,<2)",
                      viser.__version__)
            return None
        connection = connections.get(client.client_id)
        request = getattr(connection, "request", None)
        if request is None:
            return None
        values = parse_qs(urlsplit(request.path).query).get("viewer")
        return values[0] if values else None
