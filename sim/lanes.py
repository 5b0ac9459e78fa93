"""Four vehicles in the lanes of one AVX register: a numba type under which the scalar kernels
compile unchanged (the sweep's batch of flights flies four at a time in them).

``Lane4`` is four float64 values held as an LLVM ``<4 x double>``: ``+ - * /``, unary ``-``,
``abs`` and ``math.sqrt`` on it are one vector instruction each, with a float64 on either side
broadcast to the four lanes. ``sim.lane_rows.LaneRows`` holds four vehicles' state as
rows of ``Lane4``, so that a kernel written for a state array compiles for lanes as it is.

Every operation is the IEEE one of the scalar kernel, lane by lane, in the same order (numba
allows no reassociation or fused multiply-add), so four vehicles stepped in lanes are the four
scalar flights to the bit. ``math.copysign`` is one instruction too. The transcendental functions
(``math.sin``, ``cos``, ``tan``, ``asin``, ``atan2``, ``exp``, ``hypot``) call numba's own scalar
implementation once per lane, for the same reason — slow, so the kernels call ``sim.lane_math`` instead:
sin, cos, tan, asin, atan2 and hypot written in these operations, ~5× faster in lanes and the same bits
for one vehicle (glibc's vector ``libmvec`` is ~6× faster but rounds differently from its scalar libm;
``bench/bench_lanes.py`` measures the three). One difference: a division by zero gives inf or NaN in
lanes, where numba's scalar division raises ZeroDivisionError (its default ``error_model``); the
rigid body divides only by the mass, the inertias and the quaternion's norm.

What does not carry over is a branch on a value: ``if e1 > 0.0`` means nothing for four lanes. A
comparison of lanes gives a ``Mask4`` (four booleans), which has no truth value, so such a kernel
fails to compile for lanes rather than compute something else; it is written instead with
``select(condition, a, b)`` (``a if condition else b``, lane by lane), ``&`` and ``|`` for ``and`` and
``or``, and ``min``/``max`` (numba's own rule, ``max(a, b)`` is ``b if b > a else a``, lane by lane),
which mean the same for one vehicle: the firmware's tick is written so (app/control/kernels).
``isfinite``, ``math.ceil`` and ``%`` (Python's, per lane) carry over too; ``any_lane``, ``all_lanes`` and
``lane_set`` read a mask, ``lane_count`` gives a loop whose length differs by lane its longest length.
"""
from __future__ import annotations

import math
import operator

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.core.typing import signature
from numba.core.typing.templates import ConcreteTemplate, infer_global
from numba.extending import intrinsic, lower_builtin, models, register_model

LANES = 4
V4 = ir.VectorType(ir.DoubleType(), LANES)  # the LLVM type a Lane4 is held in
_F = types.float64


class Lane4Type(types.Type):
    """Four float64 lanes (an LLVM <4 x double>)."""

    def __init__(self) -> None:
        super().__init__(name="Lane4")


lane4 = Lane4Type()


@register_model(Lane4Type)
class _Lane4Model(models.PrimitiveModel):
    def __init__(self, dmm, fe_type):
        super().__init__(dmm, fe_type, V4)


def _index(i: int) -> ir.Constant:
    return ir.Constant(ir.IntType(32), i)


def splat(builder, value):
    """A float64 value broadcast to the four lanes (LLVM IR)."""
    v = ir.Constant(V4, ir.Undefined)
    for i in range(LANES):
        v = builder.insert_element(v, value, _index(i))
    return v


# -- arithmetic: one vector instruction, a float64 operand broadcast ---------------------------------
_BINARY = {operator.add: "fadd", operator.sub: "fsub", operator.mul: "fmul", operator.truediv: "fdiv",
           operator.iadd: "fadd", operator.isub: "fsub", operator.imul: "fmul", operator.itruediv: "fdiv"}


def _register_binary(op, instruction: str) -> None:
    cases = [signature(lane4, lane4, lane4), signature(lane4, _F, lane4), signature(lane4, lane4, _F)]
    infer_global(op)(type(f"_Lane4{op.__name__}", (ConcreteTemplate,), {"cases": cases}))

    def both(context, builder, sig, args):
        return getattr(builder, instruction)(args[0], args[1])

    def left_scalar(context, builder, sig, args):
        return getattr(builder, instruction)(splat(builder, args[0]), args[1])

    def right_scalar(context, builder, sig, args):
        return getattr(builder, instruction)(args[0], splat(builder, args[1]))

    lower_builtin(op, lane4, lane4)(both)
    lower_builtin(op, _F, lane4)(left_scalar)
    lower_builtin(op, lane4, _F)(right_scalar)


for _op, _instruction in _BINARY.items():
    _register_binary(_op, _instruction)


@infer_global(operator.neg)
class _Lane4Neg(ConcreteTemplate):
    cases = [signature(lane4, lane4)]


@lower_builtin(operator.neg, lane4)
def _neg(context, builder, sig, args):
    return builder.fneg(args[0])


def _vector_intrinsic(builder, name: str, *args):
    fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(V4, [V4] * len(args)), name)
    return builder.call(fn, list(args))


@infer_global(abs)
class _Lane4Abs(ConcreteTemplate):
    cases = [signature(lane4, lane4)]


@lower_builtin(abs, lane4)
def _abs(context, builder, sig, args):
    return _vector_intrinsic(builder, "llvm.fabs.v4f64", args[0])


@infer_global(math.sqrt)
class _Lane4Sqrt(ConcreteTemplate):
    cases = [signature(lane4, lane4)]


@lower_builtin(math.sqrt, lane4)
def _sqrt(context, builder, sig, args):  # IEEE sqrt is correctly rounded: the scalar result per lane
    return _vector_intrinsic(builder, "llvm.sqrt.v4f64", args[0])


@infer_global(math.copysign)
class _Lane4Copysign(ConcreteTemplate):
    cases = [signature(lane4, lane4, lane4), signature(lane4, _F, lane4), signature(lane4, lane4, _F)]


def _copysign(context, builder, sig, args):  # |a| with the sign bit of b, lane by lane: exact
    a, b = (_as_lanes(context, builder, v, t) for v, t in zip(args, sig.args))
    return _vector_intrinsic(builder, "llvm.copysign.v4f64", a, b)


for _case in _Lane4Copysign.cases:
    lower_builtin(math.copysign, *_case.args)(_copysign)


# -- transcendental functions: numba's scalar implementation, lane by lane -------------------------
def _register_per_lane(fn, n_args: int) -> None:
    infer_global(fn)(type(f"_Lane4{fn.__name__}", (ConcreteTemplate,),
                          {"cases": [signature(lane4, *([lane4] * n_args))]}))

    def per_lane(context, builder, sig, args):
        scalar = context.get_function(fn, signature(_F, *([_F] * n_args)))
        out = ir.Constant(V4, ir.Undefined)
        for i in range(LANES):
            value = scalar(builder, [builder.extract_element(a, _index(i)) for a in args])
            out = builder.insert_element(out, value, _index(i))
        return out

    lower_builtin(fn, *([lane4] * n_args))(per_lane)


for _fn in (math.sin, math.cos, math.tan, math.asin, math.exp):
    _register_per_lane(_fn, 1)
for _fn in (math.atan2, math.hypot):
    _register_per_lane(_fn, 2)


# -- making, reading, loading and storing lanes ------------------------------------------------------
@intrinsic
def lanes(typingctx, a, b, c, d):
    """Lane4 of four float64 values (lane 0 first)."""
    if not all(isinstance(t, types.Float) for t in (a, b, c, d)):
        return None

    def codegen(context, builder, sig, args):
        v = ir.Constant(V4, ir.Undefined)
        for i, (value, ty) in enumerate(zip(args, sig.args)):
            v = builder.insert_element(v, context.cast(builder, value, ty, _F), _index(i))
        return v

    return signature(lane4, a, b, c, d), codegen


@intrinsic
def lane(typingctx, v, i):
    """Lane ``i`` (0–3, not checked) of a Lane4, as a float64."""
    if v != lane4 or not isinstance(i, types.Integer):
        return None

    def codegen(context, builder, sig, args):
        return builder.extract_element(args[0], builder.trunc(args[1], ir.IntType(32)))

    return signature(_F, lane4, i), codegen


# -- masks: four booleans, what a comparison of lanes gives ------------------------------------------
_M4 = ir.VectorType(ir.IntType(1), LANES)


class Mask4Type(types.Type):
    """Four booleans (an LLVM <4 x i1>), one a lane: no truth value, so no ``if`` on it."""

    def __init__(self) -> None:
        super().__init__(name="Mask4")


mask4 = Mask4Type()


@register_model(Mask4Type)
class _Mask4Model(models.PrimitiveModel):
    def __init__(self, dmm, fe_type):
        super().__init__(dmm, fe_type, _M4)


def _as_lanes(context, builder, value, ty):
    """A Lane4 of ``value``: itself, or a float or integer broadcast to the four lanes."""
    if ty == lane4:
        return value
    return splat(builder, context.cast(builder, value, ty, _F))


_NUMBER = (_F, types.int64, types.intp)
# numba's comparisons of floats: ordered, except != (unordered), so that NaN compares as in Python
_COMPARE = {operator.lt: ("<", True), operator.le: ("<=", True), operator.gt: (">", True),
            operator.ge: (">=", True), operator.eq: ("==", True), operator.ne: ("!=", False)}


def _register_compare(op, predicate: str, ordered: bool) -> None:
    pairs = [(lane4, lane4)] + [(lane4, t) for t in _NUMBER] + [(t, lane4) for t in _NUMBER]
    infer_global(op)(type(f"_Lane4{op.__name__}", (ConcreteTemplate,),
                          {"cases": [signature(mask4, a, b) for a, b in pairs]}))

    def compare(context, builder, sig, args):
        a, b = (_as_lanes(context, builder, v, t) for v, t in zip(args, sig.args))
        return builder.fcmp_ordered(predicate, a, b) if ordered else builder.fcmp_unordered(predicate, a, b)

    for a, b in pairs:
        lower_builtin(op, a, b)(compare)


for _op, (_predicate, _ordered) in _COMPARE.items():
    _register_compare(_op, _predicate, _ordered)

for _op, _instruction in ((operator.and_, "and_"), (operator.or_, "or_")):
    infer_global(_op)(type(f"_Mask4{_op.__name__}", (ConcreteTemplate,),
                           {"cases": [signature(mask4, mask4, mask4)]}))
    lower_builtin(_op, mask4, mask4)(
        lambda context, builder, sig, args, _i=_instruction: getattr(builder, _i)(args[0], args[1]))


@infer_global(math.isfinite)
class _Lane4Isfinite(ConcreteTemplate):
    cases = [signature(mask4, lane4)]


@lower_builtin(math.isfinite, lane4)
def _isfinite(context, builder, sig, args):  # |v| < inf: false for ±inf and NaN, as the scalar isfinite
    inf = splat(builder, ir.Constant(ir.DoubleType(), math.inf))
    return builder.fcmp_ordered("<", _vector_intrinsic(builder, "llvm.fabs.v4f64", args[0]), inf)


@infer_global(math.ceil)
class _Lane4Ceil(ConcreteTemplate):
    cases = [signature(lane4, lane4)]


@lower_builtin(math.ceil, lane4)
def _ceil(context, builder, sig, args):  # exact; a float per lane (the scalar's is an int: 0, not -0.0, on (-1, 0])
    return _vector_intrinsic(builder, "llvm.ceil.v4f64", args[0])


@infer_global(operator.mod)
class _Lane4Mod(ConcreteTemplate):
    cases = [signature(lane4, lane4, _F)]


@lower_builtin(operator.mod, lane4, _F)
def _mod(context, builder, sig, args):  # Python's float %, numba's own, lane by lane
    scalar = context.get_function(operator.mod, signature(_F, _F, _F))
    out = ir.Constant(V4, ir.Undefined)
    for i in range(LANES):
        out = builder.insert_element(out, scalar(builder, [builder.extract_element(args[0], _index(i)), args[1]]),
                                     _index(i))
    return out


# -- min and max: numba's rule (Python's), lane by lane ----------------------------------------------
def _register_minmax(fn, predicate: str) -> None:
    cases = []
    for n in (2, 3, 4):
        for pattern in range(1, 2 ** n):  # any mix of lanes and floats with at least one Lane4
            cases.append(signature(lane4, *[lane4 if pattern >> i & 1 else _F for i in range(n)]))
    infer_global(fn)(type(f"_Lane4{fn.__name__}", (ConcreteTemplate,), {"cases": cases}))

    def minmax(context, builder, sig, args):
        values = [_as_lanes(context, builder, v, t) for v, t in zip(args, sig.args)]
        acc = values[0]
        for v in values[1:]:  # acc = v if v > acc else acc (max), as numba's do_minmax
            acc = builder.select(builder.fcmp_ordered(predicate, v, acc), v, acc)
        return acc

    for case in cases:
        lower_builtin(fn, *case.args)(minmax)


_register_minmax(max, ">")
_register_minmax(min, "<")


# -- select: ``a if condition else b`` for one vehicle or lane by lane -------------------------------
@intrinsic
def select(typingctx, condition, a, b):
    """``a if condition else b``: on a bool and two floats, that; on a Mask4, lane by lane (a float
    broadcast). Both a and b are computed first, so neither may raise (a division by zero does, for
    one vehicle)."""
    if isinstance(condition, types.Boolean) and isinstance(a, types.Float) and isinstance(b, types.Float):
        def scalar(context, builder, sig, args):
            return builder.select(args[0], context.cast(builder, args[1], sig.args[1], _F),
                                  context.cast(builder, args[2], sig.args[2], _F))
        return signature(_F, condition, a, b), scalar
    if condition == mask4 and all(t == lane4 or isinstance(t, (types.Float, types.Integer)) for t in (a, b)):
        def vector(context, builder, sig, args):
            return builder.select(args[0], _as_lanes(context, builder, args[1], sig.args[1]),
                                  _as_lanes(context, builder, args[2], sig.args[2]))
        return signature(lane4, condition, a, b), vector
    return None


@intrinsic
def any_lane(typingctx, condition):
    """Whether any lane of a Mask4 is true (a bool: itself)."""
    if isinstance(condition, types.Boolean):
        return signature(types.boolean, condition), lambda context, builder, sig, args: args[0]
    if condition != mask4:
        return None

    def codegen(context, builder, sig, args):
        bits = builder.bitcast(args[0], ir.IntType(LANES))
        return builder.icmp_unsigned("!=", bits, ir.Constant(ir.IntType(LANES), 0))

    return signature(types.boolean, condition), codegen


@intrinsic
def all_lanes(typingctx, condition):
    """Whether every lane of a Mask4 is true (a bool: itself)."""
    if isinstance(condition, types.Boolean):
        return signature(types.boolean, condition), lambda context, builder, sig, args: args[0]
    if condition != mask4:
        return None

    def codegen(context, builder, sig, args):
        bits = builder.bitcast(args[0], ir.IntType(LANES))
        return builder.icmp_unsigned("==", bits, ir.Constant(ir.IntType(LANES), 2 ** LANES - 1))

    return signature(types.boolean, condition), codegen


@intrinsic
def lane_count(typingctx, n):
    """A loop's length from a count held as a number: int(n) for one vehicle, the largest lane of a
    Lane4 (the lanes with fewer steps mask the rest, ``select(i < n, ...)``)."""
    if isinstance(n, (types.Integer, types.Float)):
        def scalar(context, builder, sig, args):
            return context.cast(builder, args[0], sig.args[0], types.intp)
        return signature(types.intp, n), scalar
    if n != lane4:
        return None

    def vector(context, builder, sig, args):
        top = builder.extract_element(args[0], _index(0))
        for i in range(1, LANES):
            v = builder.extract_element(args[0], _index(i))
            top = builder.select(builder.fcmp_ordered(">", v, top), v, top)
        return builder.fptosi(top, ir.IntType(64))

    return signature(types.intp, n), vector


@intrinsic
def lane_set(typingctx, condition, i):
    """Lane ``i`` (0–3, not checked) of a Mask4, as a bool."""
    if condition != mask4 or not isinstance(i, types.Integer):
        return None

    def codegen(context, builder, sig, args):
        return builder.extract_element(args[0], builder.trunc(args[1], ir.IntType(32)))

    return signature(types.boolean, condition, i), codegen
