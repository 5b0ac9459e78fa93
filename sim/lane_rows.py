"""``LaneRows``: a C-contiguous ``(n, 4)`` float64 array seen as ``n`` rows of ``sim.lanes.Lane4`` —
row i is one quantity of four vehicles — so that ``rows[i]`` loads a ``Lane4`` and ``rows[i] = v``
stores one (a float ``v`` is stored to the four lanes). A kernel written for a state array ``s``
(``s[6] * s[7]``, ``s[i] /= norm``) therefore compiles for ``LaneRows`` as it is:
``sim.rigid_body.rates`` and ``body_step`` step four vehicles at once (``tests/headless/test_lanes.py``).
``rows_of(array)`` makes the view in compiled code.
"""
from __future__ import annotations

import operator

from numba import types
from numba.core import cgutils
from numba.core.imputils import impl_ret_borrowed
from numba.core.typing import signature
from numba.core.typing.templates import ConcreteTemplate, infer_global
from numba.extending import intrinsic, lower_builtin, models, register_model

from sim.lanes import LANES, V4, lane4, splat

__all__ = ["rows_of", "lane_rows_type"]

_F = types.float64


class LaneRowsType(types.Type):
    """A C-contiguous (n, 4) float64 array read and written a row (a Lane4) at a time."""

    def __init__(self) -> None:
        self.array = types.Array(types.float64, 2, "C")
        super().__init__(name="LaneRows")


lane_rows_type = LaneRowsType()


@register_model(LaneRowsType)
class _LaneRowsModel(models.StructModel):
    def __init__(self, dmm, fe_type):
        super().__init__(dmm, fe_type, [("array", fe_type.array)])


@intrinsic
def rows_of(typingctx, array):
    """The LaneRows view of a C-contiguous (n, 4) float64 array, in compiled code; ValueError if it has
    not 4 columns. Row indices are not checked (numba checks no array's)."""
    if array != lane_rows_type.array:
        return None

    def codegen(context, builder, sig, args):
        ary = context.make_array(sig.args[0])(context, builder, args[0])
        columns = cgutils.unpack_tuple(builder, ary.shape, 2)[1]
        wrong = builder.icmp_signed("!=", columns, context.get_constant(types.intp, LANES))
        with cgutils.if_unlikely(builder, wrong):
            context.call_conv.return_user_exc(builder, ValueError,
                                              ("LaneRows needs an array of 4 columns, one a vehicle",))
        rows = cgutils.create_struct_proxy(lane_rows_type)(context, builder)
        rows.array = args[0]
        return impl_ret_borrowed(context, builder, lane_rows_type, rows._getvalue())

    return signature(lane_rows_type, array), codegen


def _row_pointer(context, builder, rows_value, index):
    rows = cgutils.create_struct_proxy(lane_rows_type)(context, builder, value=rows_value)
    ary = context.make_array(lane_rows_type.array)(context, builder, rows.array)
    ptr = cgutils.get_item_pointer(context, builder, lane_rows_type.array, ary,
                                   [index, context.get_constant(types.intp, 0)])
    return builder.bitcast(ptr, V4.as_pointer())


@infer_global(operator.getitem)
class _RowsGetitem(ConcreteTemplate):
    cases = [signature(lane4, lane_rows_type, types.intp)]


@lower_builtin(operator.getitem, lane_rows_type, types.intp)
def _rows_getitem(context, builder, sig, args):
    return builder.load(_row_pointer(context, builder, args[0], args[1]), align=8)


@infer_global(operator.setitem)
class _RowsSetitem(ConcreteTemplate):
    cases = [signature(types.none, lane_rows_type, types.intp, lane4),
             signature(types.none, lane_rows_type, types.intp, _F)]


@lower_builtin(operator.setitem, lane_rows_type, types.intp, lane4)
def _rows_setitem(context, builder, sig, args):
    builder.store(args[2], _row_pointer(context, builder, args[0], args[1]), align=8)
    return context.get_dummy_value()


@lower_builtin(operator.setitem, lane_rows_type, types.intp, _F)
def _rows_setitem_float(context, builder, sig, args):  # a float stored to the four lanes of a row
    builder.store(splat(builder, args[2]), _row_pointer(context, builder, args[0], args[1]), align=8)
    return context.get_dummy_value()
