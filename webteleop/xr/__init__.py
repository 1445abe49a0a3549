"""WebXR headset mode: the page in ``static/`` and the websocket bridge that joins it to the
shared :class:`~webteleop.session.TeleopSession` (protocol: ``docs/webxr.md``)."""

from webteleop.xr.bridge import BridgeConfig as BridgeConfig
from webteleop.xr.bridge import XRBridge as XRBridge
from webteleop.xr.bridge import start_bridge as start_bridge

__all__ = ["BridgeConfig", "XRBridge", "start_bridge"]
