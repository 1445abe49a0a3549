"""The distributed robot server over Zenoh (optional extra ``teleograsp[distributed]``):
the server that owns the arm and camera, and the clients the web app uses in its place."""

from robots.server.client import RemoteArm as RemoteArm
from robots.server.client import RemoteCamera as RemoteCamera
from robots.server.server import RobotServer as RobotServer
from robots.server.server import RobotServerConfig as RobotServerConfig

__all__ = ["RemoteArm", "RemoteCamera", "RobotServer", "RobotServerConfig"]
