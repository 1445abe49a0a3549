"""The xArm SDK's codes and what they mean, turned into the project's errors.

Three families (from the SDK's ``xarm/x3/code.py`` ``APIState`` and
``xarm/core/config/x_code.py``):

- API return codes, returned by every command: 0 = success, 1 = the controller has an
  uncleared error, 2 = it has an uncleared warning, 3..12 = transport/protocol failures, negative
  = refused on the host side (-1 not connected, -2 not ready, -6/-7 Cartesian/joint limit, ...).
- Controller error codes (``arm.error_code``, e.g. 1 = emergency stop pressed, 22 = self
  collision, 31 = collision current) and warning codes (``arm.warn_code``).
- Gripper error codes (``get_gripper_err_code``).
"""

from __future__ import annotations

from teleograsp.core.errors import ArmError

API_SUCCESS = 0
API_HAS_ERROR = 1
API_HAS_WARN = 2

API_CODES: dict[int, str] = {
    -1: "not connected (connection lost or never opened)",
    -2: "not ready (motion not enabled or state not set)",
    -3: "API exception (probably a bad parameter)",
    -4: "command does not exist",
    -6: "Cartesian limit",
    -7: "joint angle limit",
    -8: "out of range",
    -9: "emergency stop",
    -10: "no servo with that id",
    0: "success",
    1: "the controller has an uncleared error",
    2: "the controller has an uncleared warning",
    3: "reply timeout",
    4: "TCP reply length error",
    5: "TCP reply sequence number error",
    6: "TCP protocol flag error",
    7: "TCP reply does not match the command sent",
    8: "send error (socket write failed)",
    9: "state not ready to move",
    10: "result invalid or execution failed",
    11: "other error",
    12: "parameter error",
    51: "mode is not correct",
    100: "timed out waiting for the motion to finish",
    101: "too many failed state checks while waiting for the motion",
    102: "end effector has a fault",
    103: "end effector not enabled",
}

CONTROLLER_ERRORS: dict[int, str] = {
    1: "Emergency Stop Button on the controller pushed in",
    2: "Emergency IO of the control box triggered",
    3: "Emergency Stop Button of the three-state switch pressed",
    10: "servo motor error",
    11: "servo motor 1 error", 12: "servo motor 2 error", 13: "servo motor 3 error",
    14: "servo motor 4 error", 15: "servo motor 5 error", 16: "servo motor 6 error",
    17: "servo motor 7 error",
    18: "force torque sensor communication error",
    19: "end effector communication error",
    21: "kinematic error",
    22: "self-collision error",
    23: "joint angle exceeds limit",
    24: "speed exceeds limit",
    25: "planning error",
    26: "Linux RT error",
    27: "command reply error",
    28: "end module communication error",
    30: "feedback speed exceeds limit",
    31: "collision caused abnormal current",
    32: "three-point circle calculation error",
    33: "controller GPIO error",
    34: "recording timeout",
    35: "safety boundary limit",
    36: "too many delay commands",
    37: "abnormal movement in manual mode",
    38: "abnormal joint angle",
    39: "power board master/slave IC communication error",
    40: "no error-free joint trajectory (IK failed)",
    60: "linear speed exceeded the limit in servo_j mode",
    110: "robot arm base board communication error",
    111: "control box external 485 device communication error",
}

CONTROLLER_WARNINGS: dict[int, str] = {
    11: "controller command cache is full",
    12: "user instruction parameter error",
    13: "user command control code does not exist",
    14: "user instruction has no solution",
    15: "Modbus command buffer full",
}

GRIPPER_ERRORS: dict[int, str] = {
    9: "gripper current detection error",
    11: "gripper current overlimit",
    12: "gripper speed overlimit",
    14: "gripper position command overlimit",
    15: "gripper EEPROM read/write error",
    20: "gripper driver IC hardware error",
    21: "gripper driver IC initialisation error",
    23: "gripper large motor position deviation",
    25: "gripper command over software limit",
    26: "gripper feedback position software limit",
    33: "gripper drive overloaded",
    34: "gripper motor overload",
    36: "gripper driver type error",
}

# Warnings that mean the controller refused the command just sent (not mere advisories).
REFUSING_WARNINGS = frozenset({12, 13, 14})


def describe(table: dict[int, str], code: int, family: str) -> str:
    return table.get(int(code), f"unknown {family} {code}")


class XArmError(ArmError):
    """The xArm SDK or controller reported a failure.

    Attributes:
        code: the numeric code.
        family: ``"api"``, ``"controller-error"``, ``"controller-warning"`` or ``"gripper"``.
        meaning: the code's meaning in words.
        command: the SDK call that failed.
    """

    def __init__(self, command: str, code: int, family: str, meaning: str) -> None:
        self.command = command
        self.code = int(code)
        self.family = family
        self.meaning = meaning
        super().__init__(f"xArm {command} failed: {family} code {code} ({meaning})")


def api_error(command: str, code: int) -> XArmError:
    return XArmError(command, code, "api", describe(API_CODES, code, "API code"))


def controller_error(command: str, code: int) -> XArmError:
    return XArmError(command, code, "controller-error",
                     describe(CONTROLLER_ERRORS, code, "controller error"))


def controller_warning(command: str, code: int) -> XArmError:
    return XArmError(command, code, "controller-warning",
                     describe(CONTROLLER_WARNINGS, code, "controller warning"))


def gripper_error(command: str, code: int) -> XArmError:
    return XArmError(command, code, "gripper", describe(GRIPPER_ERRORS, code, "gripper error"))
