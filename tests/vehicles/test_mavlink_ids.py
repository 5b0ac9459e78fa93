"""No raw MAVLink numbers in app/vehicles/ where pymavlink has a name for them (read with ``ast``).

Three places a raw id hides, each checked precisely (an ordinary number elsewhere is never flagged):

- a constant written as a number that pymavlink names: ``HOME_POSITION = 242``, ``NAV_TAKEOFF = 22``,
  ``MISSION_TYPE_ALL = 255`` (the name, or the name after a ``MAV_CMD_``/``MAV_FRAME_``-style prefix, is
  pymavlink's for that very value, in one of the ``FAMILIES`` of ids and codes);
- the id argument of a command: ``MAVLink_command_long_message`` / ``_int_message`` and the source's
  ``command_long`` with a literal command, or a literal message id as param1 of SET_MESSAGE_INTERVAL /
  REQUEST_MESSAGE;
- a comparison of a message or command id with a literal (``msg_id == 22``, ``cmd in (400, 176)``).
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

from app.vehicles.mavlink_common import mavlink

ROOT = Path(__file__).resolve().parents[2]
FILES = sorted((ROOT / "app" / "vehicles").rglob("*.py"))
ID_NAMES = {"command", "cmd", "msg_id", "msgid", "message_id", "mission_type"}
MESSAGE_ARG_COMMANDS = {"MAV_CMD_SET_MESSAGE_INTERVAL", "MAV_CMD_REQUEST_MESSAGE", "MAV_CMD_GET_MESSAGE_INTERVAL"}


# the protocol's ids and codes: messages, commands, frames, mission types and results, command results (the
# mode flags and autopilot types stay numbers in the pure modules the HTTP API imports: modes, px4_modes)
FAMILIES = ("MAVLINK_MSG_ID_", "MAV_CMD_", "MAV_FRAME_", "MAV_MISSION_", "MAV_RESULT_")


def _pymavlink_constants() -> dict[str, int]:
    return {k: v for k, v in vars(mavlink).items()
            if k.startswith(FAMILIES) and isinstance(v, int) and not isinstance(v, bool)}


CONSTANTS = _pymavlink_constants()


def _int_literal(node) -> bool:
    return isinstance(node, ast.Constant) and type(node.value) is int


def _pymavlink_name_for(name: str, value: int):
    """pymavlink's constant that ``name`` (a module constant) spells out with the same value, or None."""
    for full, v in CONSTANTS.items():
        if v == value and (full == name or full.endswith("_" + name)):
            return full
    return None


def _assigned_constants(tree):
    """(line, name, value) of every UPPER_CASE name bound to an int literal (also in tuple assignments)."""
    for node in ast.walk(tree):
        if not isinstance(node, (ast.Assign, ast.AnnAssign)) or node.value is None:
            continue
        targets = node.targets if isinstance(node, ast.Assign) else [node.target]
        for target in targets:
            pairs = []
            if isinstance(target, ast.Name):
                pairs = [(target, node.value)]
            elif isinstance(target, ast.Tuple) and isinstance(node.value, ast.Tuple) \
                    and len(target.elts) == len(node.value.elts):
                pairs = list(zip(target.elts, node.value.elts))
            for t, v in pairs:
                if isinstance(t, ast.Name) and t.id.isupper() and _int_literal(v):
                    yield node.lineno, t.id, v.value


def _terminal_name(node):
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        return node.attr
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "get_msgId":
        return "msg_id"
    return None


def _literals(node) -> list:
    if _int_literal(node):
        return [node]
    if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
        return [e for e in node.elts if _int_literal(e)]
    return []


def raw_ids(path: Path, root: Path = ROOT) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    rel = path.relative_to(root)
    found = []
    for line, name, value in _assigned_constants(tree):
        full = _pymavlink_name_for(name, value)
        if full is not None:
            found.append(f"{rel}:{line}: {name} = {value}: use mavlink.{full}")
    for node in ast.walk(tree):
        if isinstance(node, ast.Compare):
            sides = [node.left, *node.comparators]
            if any(_terminal_name(s) in ID_NAMES for s in sides):
                for s in sides:
                    for lit in _literals(s):
                        found.append(f"{rel}:{lit.lineno}: an id compared with the number {lit.value}")
        elif isinstance(node, ast.Call):
            fname = _terminal_name(node.func)
            command = param1 = None
            if fname in ("MAVLink_command_long_message", "MAVLink_command_int_message") and len(node.args) > 4:
                command, param1 = node.args[2], node.args[4 if fname.endswith("long_message") else 5]
            elif fname == "command_long" and node.args:
                command = node.args[0]
                params = node.args[1] if len(node.args) > 1 else None
                param1 = params.elts[0] if isinstance(params, (ast.Tuple, ast.List)) and params.elts else None
            if command is not None and _int_literal(command):
                found.append(f"{rel}:{node.lineno}: command {command.value} as a number")
            if command is not None and _terminal_name(command) in MESSAGE_ARG_COMMANDS and param1 is not None \
                    and _int_literal(param1):
                found.append(f"{rel}:{node.lineno}: message id {param1.value} as a number")
    return found


def test_the_checks_find_each_kind_of_raw_id(tmp_path):
    sample = tmp_path / "sample.py"
    sample.write_text(
        "HOME_POSITION = 242\n"
        "NAV_WAYPOINT, SPEED = 16, 5\n"
        "RETRIES = 3\n"
        "m.MAVLink_command_long_message(1, 1, 511, 0, 33, 20000, 0, 0, 0, 0, 0)\n"
        "m.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 242, 0, 0, 0, 0, 0, 0)\n"
        "src.command_long(400, (1, 0))\n"
        "if msg_id == 22 or msg.command in (176, mavlink.MAV_CMD_NAV_LAND) or count == 3:\n"
        "    pass\n", encoding="utf-8")
    found = raw_ids(sample, tmp_path)
    text = "\n".join(found)
    assert "HOME_POSITION = 242" in text and "NAV_WAYPOINT = 16" in text
    assert "RETRIES" not in text and "SPEED" not in text and "number 3" not in text
    assert "command 511" in text and "message id 242" in text and "command 400" in text
    assert "number 22" in text and "number 176" in text
    assert len(found) == 7, text


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT / "app" / "vehicles")))
def test_no_raw_mavlink_ids_in_app_vehicles(path):
    found = raw_ids(path)
    assert not found, "raw MAVLink numbers where pymavlink has names:\n" + "\n".join(found)
