"""The host Protocols (``mavlink_vehicle/host.py``, ``mavlink_link/host.py``) against what they describe.

The component modules annotate the vehicle / source with a Protocol instead of importing the concrete
class (no import cycle: tests/test_import_graph.py). Nothing checks a Protocol at run time, so these
tests do: each declares *exactly* what its components use (read from their source with ``ast``), and
a real ``MavlinkVehicle`` / ``MavlinkSource`` has every declared member with a value of the declared
type and methods with the declared parameters.
"""
from __future__ import annotations

import ast
import collections
import inspect
import typing
from pathlib import Path

import pytest

from app.vehicles.mavlink_link import host as link_host
from app.vehicles.mavlink_vehicle import host as vehicle_host

ROOT = Path(__file__).resolve().parents[2]
VEHICLE_COMPONENTS = [ROOT / "app/vehicles/mavlink_vehicle" / f"{m}.py" for m in
                      ("guidance", "params", "failsafe", "telemetry", "mission", "mission_protocol", "commands", "flavour",
                       "inbound")]
LINK_COMPONENTS = [ROOT / "app/vehicles/mavlink_link" / f"{m}.py" for m in
                   ("actions", "mission", "mission_progress", "mission_transfer", "snapshot", "camera")]


def members(proto: type) -> set[str]:
    """The names a Protocol declares: annotated attributes, methods and properties."""
    names = set(proto.__dict__.get("__annotations__", {}))
    names.update(k for k, v in vars(proto).items()
                 if not k.startswith("_") and (inspect.isfunction(v) or isinstance(v, property)))
    return names


def member_types(proto: type) -> dict[str, object]:
    """Name -> declared type of a Protocol's attributes and properties (a property's: what its getter returns)."""
    types = dict(typing.get_type_hints(proto))
    for name, value in vars(proto).items():
        if isinstance(value, property):
            types[name] = typing.get_type_hints(value.fget)["return"]
    return types


def is_protocol(hint) -> bool:
    return isinstance(hint, type) and getattr(hint, "_is_protocol", False)


def host_uses(paths: list[Path], proto_name: str) -> dict[str, set[str]]:
    """Attribute of the host -> the attributes used on that attribute, over the modules' source.

    The host is any parameter annotated ``proto_name``, an attribute a class stores it in
    (``self.src = src``) and a local name bound to either; ``x = host.attr`` binds ``x`` to that attribute."""
    used: dict[str, set[str]] = collections.defaultdict(set)
    for path in paths:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        stored: set[str] = set()  # self.<name> holds the host
        functions = [n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]

        def params(fn) -> set[str]:
            args = fn.args.posonlyargs + fn.args.args + fn.args.kwonlyargs
            return {a.arg for a in args if a.annotation is not None and ast.unparse(a.annotation) == proto_name}

        for fn in functions:
            for node in ast.walk(fn):
                if isinstance(node, ast.Assign) and isinstance(node.value, ast.Name) and node.value.id in params(fn):
                    stored.update(t.attr for t in node.targets if isinstance(t, ast.Attribute)
                                  and isinstance(t.value, ast.Name) and t.value.id == "self")
        for fn in functions:
            hosts = params(fn)
            parts: dict[str, str] = {}  # local name -> the host attribute it holds

            def is_host(e) -> bool:
                return (isinstance(e, ast.Name) and e.id in hosts) or (
                    isinstance(e, ast.Attribute) and isinstance(e.value, ast.Name) and e.value.id == "self"
                    and e.attr in stored)

            other: set[str] = set()  # local names also bound to something else: no alias
            for node in ast.walk(fn):  # aliases
                if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
                    name = node.targets[0].id
                    if is_host(node.value):
                        hosts.add(name)
                    elif isinstance(node.value, ast.Attribute) and is_host(node.value.value):
                        parts[name] = node.value.attr
                    else:
                        other.add(name)
            for name in other:
                parts.pop(name, None)
            for node in ast.walk(fn):
                if not isinstance(node, ast.Attribute):
                    continue
                if is_host(node.value):
                    used[node.attr]  # noqa: B018 (registers the attribute)
                elif isinstance(node.value, ast.Attribute) and is_host(node.value.value):
                    used[node.value.attr].add(node.attr)
                elif isinstance(node.value, ast.Name) and node.value.id in parts:
                    used[parts[node.value.id]].add(node.attr)
    return used


@pytest.mark.parametrize("proto, paths", [(vehicle_host.VehicleHost, VEHICLE_COMPONENTS),
                                          (link_host.SourceHost, LINK_COMPONENTS)], ids=["vehicle", "link"])
def test_the_protocol_declares_exactly_what_the_components_use(proto, paths):
    used = host_uses(paths, proto.__name__)
    declared = members(proto)
    assert set(used) - declared == set(), f"used on the host but not declared in {proto.__name__}"
    assert declared - set(used) == set(), f"declared in {proto.__name__} but no component uses it"
    types = member_types(proto)
    parts = [attr for attr in used if is_protocol(types.get(attr))]
    assert parts, f"{proto.__name__} declares no component part as a Protocol"
    for attr in parts:  # a component's part, declared as its own small Protocol
        part = types[attr]
        assert used[attr] == members(part), \
            f"{proto.__name__}.{attr}: {part.__name__} must declare exactly {sorted(used[attr])}"


def _conforms(value, hint) -> bool:
    origin = typing.get_origin(hint)
    if hint is typing.Any:
        return True
    if origin is typing.Union:
        return any(_conforms(value, h) for h in typing.get_args(hint))
    if hint is type(None):
        return value is None
    if hint is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if origin is not None:
        return isinstance(value, origin)
    if is_protocol(hint):
        return all(hasattr(value, m) for m in members(hint))
    return isinstance(value, hint)


def _signature(fn) -> list[tuple[str, object, bool]]:
    params = inspect.signature(fn).parameters.values()
    return [(p.name, p.kind, p.default is not inspect.Parameter.empty) for p in params]


def check_implements(obj, proto) -> None:
    types = member_types(proto)
    for name in sorted(members(proto)):
        assert hasattr(obj, name), f"{type(obj).__name__} has no {name} ({proto.__name__} declares it)"
        declared = vars(proto).get(name)
        if inspect.isfunction(declared):
            concrete = getattr(type(obj), name)
            assert _signature(concrete) == _signature(declared), f"{type(obj).__name__}.{name}: other parameters"
        else:
            value = getattr(obj, name)
            assert _conforms(value, types[name]), f"{type(obj).__name__}.{name} = {value!r} is no {types[name]}"
            part = types[name]
            if is_protocol(part):
                for method in members(part):
                    if inspect.isfunction(vars(part).get(method)):
                        assert _signature(getattr(type(value), method)) == _signature(vars(part)[method]), \
                            f"{type(value).__name__}.{method}: other parameters than {part.__name__} declares"
    assert isinstance(obj, proto)  # (runtime_checkable: the members exist, as checked in detail above)


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_a_real_vehicle_implements_the_vehicle_host(autopilot):
    from app.vehicles.mavlink_vehicle.config import VehicleConfig
    from app.vehicles.mavlink_vehicle.vehicle import MavlinkVehicle

    vehicle = MavlinkVehicle(VehicleConfig(autopilot=autopilot))  # not started: no socket, no thread
    try:
        check_implements(vehicle, vehicle_host.VehicleHost)
    finally:
        vehicle.io.close()


def test_a_real_source_implements_the_source_host():
    from app.vehicles.mavlink_link.source import MavlinkSource

    src = MavlinkSource("udpin:127.0.0.1:14550")  # not started: no socket, no thread
    try:
        check_implements(src, link_host.SourceHost)
        assert src.started is False
        mark = src.alert_mark()
        src.alert("a component's alert")
        assert src.alerts_since(mark) == ["a component's alert"]
    finally:
        src.io.close()
