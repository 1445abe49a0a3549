"""webteleop: the browser operator app (viser) over a UI-free :class:`TeleopSession`.

The session holds the state and logic (gizmo target, follow mode, gripper, waypoints, IK preview,
detections, the buttons' actions); UIs (the viser app in :mod:`webteleop.app`, the WebXR bridge)
call it through a per-client :class:`ClientHandle` and follow it with ``session.subscribe``.
Importing this package does not import viser or MuJoCo.
"""

from webteleop.client import ClientHandle as ClientHandle
from webteleop.control import ControlArbiter as ControlArbiter
from webteleop.session import SessionConfig as SessionConfig
from webteleop.session import SessionEvent as SessionEvent
from webteleop.session import TeleopSession as TeleopSession

__all__ = ["ClientHandle", "ControlArbiter", "SessionConfig", "SessionEvent", "TeleopSession"]
