"""The kernel arrays are addressed by name: every slot comes from one declared table (sim/slots.py), no
compiled kernel indexes a layout array by a number, and the lanes' common-path rule holds on the source.

The index rule, for every subscript ``a[...]`` of a variable inside a compiled function (``@kernel``,
``@njit``) of the kernel modules: no integer literal as an index or a slice bound (``m[7]``,
``x[0:3]``); a literal offset only in ``NAME + k`` with NAME a layout constant (or a local alias of
one, ``g = X_GOOD``) whose field holds more than k slots and whose slots have no names of their own
(``x[X_GOOD + 10]`` must be ``x[X_GOOD + M_VN]``, ``m[M_POS + 1]`` must be ``m[M_PE]``); ``row + k``
with a lower-case variable is a row offset (``wind[k + 1, WIND_N]``), left to the code. A literal row
index is allowed where another element of the same subscript is a name (``wind[0, WIND_N]``).
"""
from __future__ import annotations

import ast
import importlib
import sys
from pathlib import Path

import pytest

from sim.sensors import MEASUREMENT, Measurement, SensorConfig, Sensors
from sim.slots import Layout

from app.control.kernels import layout as L

ROOT = Path(__file__).resolve().parents[2]
# the modules whose compiled code reads layout arrays
CONTROL_KERNELS = ("app.control.kernels.tick", "app.control.kernels.tick_lanes", "app.control.kernels.loops",
                   "app.control.kernels.observer", "app.control.kernels.indi", "app.control.kernels.euler",
                   "app.control.kernels.mixing", "app.control.kernels.fades", "app.control.kernels.wind_force")
KERNEL_MODULES = (*CONTROL_KERNELS, "app.headless.hover_loop", "app.headless.lanes_loop", "app.survey.segment_profile",
                  "app.survey.mission_loop", "sim.rigid_body", "sim.sensors", "sim.dryden", "sim.sines",
                  "sim.wind_series")
# modules with compiled code this check leaves out, and why
NOT_CHECKED = {
    "sim.lane_math": "its c[k] are the coefficients of z^k of a polynomial, not a layout array",
    "app.metrics": "its totals[0..3] are a sum's four running totals (sample i into total i mod 4)",
}
# the modules that declare layouts, and the prefix of each table's constants in its module: every
# module-level int of that prefix must come from the table
DECLARED = {
    "app.control.kernels.layout": {"X": "X_", "P": "P_", "S": "S_", "OBS": "O_", "INDI": "I_", "GAINS": "G_"},
    "sim.sensors": {"MEASUREMENT": "M_", "SENSOR_STATE": "SS_", "SENSOR_CONFIG": "SC_", "NAV_NOISE": "W_",
                    "MEAS_NOISE": "W_"},
    "sim.rigid_body": {"BODY": "B_", "MOTORS": "MOTOR_", "AIRFRAME": "P_", "TRUTH": "T_"},
    "sim.dryden": {"DRYDEN": "DW_", "DRYDEN_NOISE": "DN_"},
    "sim.sines": {"SINE_ROW": "SN_", "AXES": "AX_"},
    "sim.wind_series": {"WIND": "WIND_"},
    "app.headless.hover_loop": {"RECORD": "R_", "LEAN": "L_", "WIND_SAMPLE": "WS_", "ALERT": "A_"},
    "app.survey.mission_loop": {"SEGMENT": "SG_", "LINE": "LN_", "TRIGGER": "TR_", "EXPOSURE": "EX_", "MOTION": "MO_",
                                "TRACK": "TK_", "COUNTS": "OUT_"},
}
COMPILED_DECORATORS = {"kernel", "njit", "jit", "compiled"}


def _layouts() -> list[tuple[str, str, Layout]]:
    return [(mod, name, getattr(importlib.import_module(mod), name)) for mod, tables in DECLARED.items()
            for name in tables]


def _names() -> tuple[dict[str, int], set[str]]:
    """Every layout constant -> how many slots from it are its own; the fields whose slots have names of
    their own (a record of another layout, or named parts)."""
    sizes: dict[str, int] = {}
    records: set[str] = set()
    for _, _, layout in _layouts():
        for name, size in layout.sizes().items():
            sizes[name] = max(size, sizes.get(name, 0))
        records.update(f.name for f in layout.fields if f.record is not None or f.parts)
    return sizes, records


# -- the tables ------------------------------------------------------------------------------
@pytest.mark.parametrize("module, table, layout", _layouts(), ids=lambda v: v if isinstance(v, str) else "")
def test_every_slot_is_one_fields_and_every_constant_comes_from_its_table(module, table, layout):
    assert layout.size > 0
    assert layout.covered() == [1] * layout.size, f"{module}.{table}: a slot held by no field or by two"
    mod = importlib.import_module(module)
    for name, offset in layout.constants().items():
        assert getattr(mod, name) == offset, f"{module}.{name} is not its {table} offset {offset}"
    prefix = DECLARED[module][table]
    same_prefix = [t for t, p in DECLARED[module].items() if p == prefix]
    known = set().union(*(getattr(mod, t).constants() for t in same_prefix))
    loose = [n for n, v in vars(mod).items()
             if n.startswith(prefix) and type(v) is int and n not in known]
    assert not loose, f"{module}: {loose} look like {table} slots but are not in its table (declare them there)"


def test_the_controller_arrays_keep_their_sizes_and_their_shared_blocks():
    assert (L.N_X, L.N_P, L.N_S, L.N_M, L.OBS_N, L.N_GAINS) == (L.X.size, L.P.size, L.S.size, MEASUREMENT.size,
                                                                 L.OBS.size, L.GAINS.size)
    # INDI reads the observer's slots: the names both tables give agree, and it stays inside them
    shared = set(L.INDI.constants()) & set(L.OBS.constants())
    assert {"O_ANGLE", "O_RATE", "O_EST", "O_TAU"} <= shared
    assert all(L.INDI.constants()[n] == L.OBS.constants()[n] for n in shared) and L.INDI_SLOTS <= L.OBS_N
    # the lanes save X_OBS .. X_POS_RUNNING as one block (tick_lanes.SAVED_ROWS)
    assert L.X_POS_OBS == L.X_OBS + 3 * L.OBS_N and L.X_POS_RUNNING == L.X_POS_OBS + 3 * L.OBS_N
    assert [f.name.lower() for f in L.GAINS.fields] == ["g_" + ("tilt" if n == "tilt_max" else n) for n in L.SLEW_GAINS]


def test_a_layout_refuses_a_name_twice_and_parts_that_do_not_fit():
    t = Layout("t")
    t.slot("A", 2)
    with pytest.raises(ValueError, match="named twice"):
        t.slot("A")
    with pytest.raises(ValueError, match="record or part names 2"):
        t.slot("B", 3, parts=("B0", "B1"))
    with pytest.raises(ValueError, match="whole number"):
        t.slot("C", 0)
    assert t.size == 2 and t.covered() == [1, 1]


def test_the_measurement_slots_are_the_measurement_fields_in_order():
    """sensors_measure writes by the M_* names; Measurement reads its fields by position: with no noise
    each field must come back as the value it was given."""
    quiet = SensorConfig(attitude_noise_rad=0.0, rate_noise_rad_s=0.0, nav_horizontal_sigma_m=0.0,
                         nav_vertical_sigma_m=0.0, nav_velocity_sigma_m_s=0.0)
    m = Sensors(quiet, seed=1).measure(1.5, (0.1, 0.2, 0.3), (0.4, 0.5, 0.6), (7.0, 8.0, 9.0), (10.0, 11.0, 12.0))
    assert tuple(m) == pytest.approx((1.5, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0))
    assert len(Measurement._fields) == MEASUREMENT.size
    assert [Measurement._fields[getattr(L, n)] for n in ("M_T", "M_YAW", "M_R", "M_PD", "M_VN")] == \
        ["t_s", "yaw_rad", "rate_r_rad_s", "pos_d_m", "vel_n_m_s"]


# -- no raw index in compiled code ------------------------------------------------------------
def _source(module: str) -> ast.Module:
    return ast.parse((ROOT / (module.replace(".", "/") + ".py")).read_text())


def _compiled_functions(tree: ast.Module):
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            for d in node.decorator_list:
                f = d.func if isinstance(d, ast.Call) else d
                if (f.id if isinstance(f, ast.Name) else getattr(f, "attr", None)) in COMPILED_DECORATORS:
                    yield node
                    break


def _int(node) -> bool:
    return isinstance(node, ast.Constant) and type(node.value) is int


def _aliases(fn: ast.FunctionDef, sizes: dict[str, int]) -> dict[str, str]:
    """Local names bound only to a layout constant (``g = X_GOOD``)."""
    bound: dict[str, list] = {}
    for node in ast.walk(fn):
        if isinstance(node, ast.Assign):
            for target in node.targets:
                if isinstance(target, ast.Name):
                    bound.setdefault(target.id, []).append(node.value)
    return {n: v[0].id for n, v in bound.items()
            if len(v) == 1 and isinstance(v[0], ast.Name) and v[0].id in sizes}


def _index_problems(element, named_elsewhere: bool, sizes, records, aliases) -> list[str]:
    if _int(element):
        return [] if named_elsewhere else ["a literal index"]
    if isinstance(element, ast.Slice):
        bounds = (element.lower, element.upper, element.step)
        return ["a slice of literals"] if any(b is not None and _int(b) for b in bounds) else []
    if isinstance(element, ast.UnaryOp) and _int(element.operand):
        return ["a literal index"]
    if not any(_int(n) for n in ast.walk(element)):
        return []
    if isinstance(element, ast.BinOp) and isinstance(element.op, ast.Add) and _int(element.right) \
            and isinstance(element.left, ast.Name):
        base = aliases.get(element.left.id, element.left.id)
        k = element.right.value
        if base in records:
            return [f"{base} + {k}: a slot with a name of its own (a record's or a part's)"]
        if base in sizes:
            return [] if k < sizes[base] else [f"{base} + {k}: past the {sizes[base]} slots of {base}"]
        if base[:1].islower():
            return []  # a row offset from a variable (the next row, a base passed in)
    return [f"a number in {ast.unparse(element)}"]


def _raw_indexes(module: str) -> list[str]:
    sizes, records = _names()
    found: list[tuple[int, int, str]] = []
    for fn in _compiled_functions(_source(module)):
        aliases = _aliases(fn, sizes)
        for node in ast.walk(fn):
            if not (isinstance(node, ast.Subscript) and isinstance(node.value, (ast.Name, ast.Subscript))):
                continue
            elements = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
            named = [any(isinstance(n, ast.Name) and n.id in sizes for n in ast.walk(e)) for e in elements]
            for i, e in enumerate(elements):
                for why in _index_problems(e, any(named[:i] + named[i + 1:]), sizes, records, aliases):
                    found.append((node.lineno, node.col_offset,
                                  f"{module}:{node.lineno} {fn.name}: {ast.unparse(node)} ({why})"))
    return [text for _, _, text in sorted(found)]


def test_every_module_with_compiled_code_or_a_layout_is_checked():
    """A new kernel module, or a new table, is checked from the start (or left out here, with a reason)."""
    compiled, tables = set(), {}
    for path in sorted([*(ROOT / "app").rglob("*.py"), *(ROOT / "sim").rglob("*.py")]):
        module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        tree = ast.parse(path.read_text())
        if any(True for _ in _compiled_functions(tree)):
            compiled.add(module)
        found = {t.id for node in tree.body if isinstance(node, ast.Assign) and isinstance(node.value, ast.Call)
                 and getattr(node.value.func, "id", None) == "Layout" for t in node.targets if isinstance(t, ast.Name)}
        if found:
            tables[module] = found
    assert compiled == set(KERNEL_MODULES) | set(NOT_CHECKED), compiled ^ (set(KERNEL_MODULES) | set(NOT_CHECKED))
    assert tables == {m: set(t) for m, t in DECLARED.items()}


@pytest.mark.parametrize("module", KERNEL_MODULES)
def test_no_compiled_kernel_indexes_a_layout_array_by_a_number(module):
    assert _raw_indexes(module) == []


def test_the_index_check_finds_raw_numbers(tmp_path, monkeypatch):
    """The check itself: the kinds of raw index it must refuse, and the named forms it must let pass."""
    src = '''
from sim.kernel import kernel
@kernel
def f(x, m, rec, wind, k):
    g = X_GOOD
    a = m[7] + m[7 + k] + x[X_GOOD + 10] + x[g + 10] + x[X_EST + 3] + rec[k, 0] + x[0:3].sum()
    b = m[M_PN] + x[X_GOOD + M_VN] + x[X_EST + 2] + wind[k + 1, WIND_N] + wind[0, WIND_E] + x[X_OBS + k]
    return a + b + m[M_POS + 1]
'''
    (tmp_path / "fake_kernels.py").write_text(src)
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    found = [f.split(": ", 1)[1].split(" (")[0] for f in _raw_indexes("fake_kernels")]
    assert found == ["m[7]", "m[7 + k]", "x[X_GOOD + 10]", "x[g + 10]", "x[X_EST + 3]", "rec[k, 0]", "x[0:3]",
                     "m[M_POS + 1]"]


# -- the lanes' common path (app/control/kernels/tick.py's docstring, rules 1 and 3) ----------------
# what tick calls only on a branch on_common_path rules out (a fault, fresh observers or gains, a slew)
OFF_THE_COMMON_PATH = {"fault_tick", "reset_observers", "axis_reset", "slew_step", "reset_translational"}
TICK_LANES_OWN = {"on_common_path", "_keep", "_observer_slots"}


def _functions() -> dict[str, ast.FunctionDef]:
    out: dict[str, ast.FunctionDef] = {}
    for module in CONTROL_KERNELS:
        for node in _source(module).body:
            if isinstance(node, ast.FunctionDef):
                assert node.name not in out, f"two kernels named {node.name}: the call graph below needs one"
                out[node.name] = node
    return out


def _calls(node) -> set[str]:
    return {n.func.id for n in ast.walk(node) if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)}


def _reached(start: str, functions, stop=frozenset()) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        name = todo.pop()
        if name in seen or name not in functions or name in stop:
            continue
        seen.add(name)
        todo.extend(_calls(functions[name]))
    return seen


def _branch_tests(fn: ast.FunctionDef) -> list[ast.expr]:
    return [n.test for n in ast.walk(fn) if isinstance(n, (ast.If, ast.IfExp, ast.While))]


def _layout_names(node) -> set[str]:
    sizes, _ = _names()
    return {n.id for n in ast.walk(node)
            if isinstance(n, ast.Name) and n.id in sizes and n.id[:2] in ("X_", "S_", "P_")}


def test_tick_lanes_calls_only_kernels_tick_calls():
    """Rule 1: one copy of the maths: what tick_lanes computes, it computes with tick's own kernels."""
    functions = _functions()
    lanes_calls = {c for c in _calls(functions["tick_lanes"]) if c in functions} - TICK_LANES_OWN
    assert lanes_calls, "tick_lanes calls no kernel of tick's?"
    assert lanes_calls <= _reached("tick", functions), lanes_calls - _reached("tick", functions)


def test_every_slot_tick_branches_on_is_a_condition_of_the_common_path():
    """Rule 3: a branch of tick (or of a kernel it runs where tick_lanes reads the value from x) on a slot
    of x, s or p that on_common_path does not check would let the lanes take the common path where the
    scalar tick does not; and what tick calls only off the common path is called under such a branch."""
    functions = _functions()
    shared = set().union(*(_reached(c, functions) for c in _calls(functions["tick_lanes"]) if c in functions))
    checked = (_reached("tick", functions, stop=frozenset(OFF_THE_COMMON_PATH | shared)) | {"tick"}) - shared
    assert {"blend_apply", "attitude_update", "position_update", "hand_over_decay", "motor_alpha"} <= checked
    guard = functions["on_common_path"]
    lanes_guards = set().union(*(_calls(t) for t in _branch_tests(functions["tick_lanes"])))
    known_names, known_calls = _layout_names(guard), _calls(guard) | lanes_guards
    for name in sorted(checked):
        for test in _branch_tests(functions[name]):
            missing = _layout_names(test) - known_names
            assert not missing, f"{name} branches on {sorted(missing)} ({ast.unparse(test)}): add it to on_common_path"
            unknown = {c for c in _calls(test) if c in functions} - known_calls
            assert not unknown, f"{name} branches on {sorted(unknown)}: a condition on_common_path does not check"
    # the kernels off the common path are called only under a branch on_common_path (or tick_lanes) checks
    tick = functions["tick"]
    for node in ast.walk(tick):
        if isinstance(node, ast.If):
            guarded = bool(_layout_names(node.test) & known_names or _calls(node.test) & known_calls)
            inside = set().union(*(_calls(s) for s in node.body))
            assert guarded or not inside & OFF_THE_COMMON_PATH, ast.unparse(node.test)
    top_level = set().union(*(_calls(s) for s in tick.body if not isinstance(s, ast.If)))
    assert not top_level & OFF_THE_COMMON_PATH, top_level & OFF_THE_COMMON_PATH


def test_the_survey_loops_rows_have_the_column_names_their_readers_use():
    """The compiled survey loop writes its track and motion rows by its TRACK and MOTION tables; the
    flight's result is read by column name (MissionResult.track_column, rolling_shutter.MOTION_COLUMNS)."""
    from app.survey import mission, mission_loop, rolling_shutter

    assert mission.TRACK_COLUMNS is mission_loop.TRACK_COLUMNS and len(mission.TRACK_COLUMNS) == mission_loop.N_TK
    assert mission_loop.PHOTO_MOTION_COLUMNS == rolling_shutter.MOTION_COLUMNS
    assert mission_loop.TRACK_COLUMNS[mission_loop.TK_P_RAD_S] == "p_rad_s"
