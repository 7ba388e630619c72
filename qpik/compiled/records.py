"""The compiled tick's records: one int64 row per task or box limit, its fields and
the addresses of the arrays its compiled rows read (:mod:`qpik.compiled.rows` names
the fields). Each builder appends the objects whose memory a record points into to a
``keep`` list, which must outlive the records.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import numpy as np

from ..limits.acceleration_limit import AccelerationLimit
from ..limits.base import Box
from ..limits.configuration_limit import ConfigurationLimit
from ..limits.velocity_limit import VelocityLimit
from ..tasks.frame_task import FrameTask
from . import rows
from .pointers import address

FRAME_KINDS = {"site": 0, "body": 1, "geom": 2}
POSE = {
    "site": ("site_xpos", "site_xmat"),
    "body": ("xpos", "xmat"),
    "geom": ("geom_xpos", "geom_xmat"),
}
"""Each frame type's pose arrays in ``MjData``."""


def posture_records(postures: list, row0s: list[int], nv: int, keep: list) -> np.ndarray:
    """The :class:`~qpik.PostureTask` records for :func:`~qpik.compiled.rows.posture_rows`
    (task ``i``'s rows from row ``row0s[i]``); their arrays are appended to ``keep``."""
    width = len(rows.POSTURE_FIELDS) - 1 + nv
    table = np.zeros((len(postures), width), dtype=np.int64)
    for i, (t, row0) in enumerate(zip(postures, row0s)):
        e = np.zeros(nv)
        q_d = np.ascontiguousarray(t._q_d, dtype=np.float64)
        keep += [e, q_d, t]
        fields = dict(
            row0=row0, dim=t.dim, all=int(t._all), q_d=address(q_d),
            cost=address(t.cost), weights=address(t._weights), e=address(e),
        )  # fmt: skip
        for name, value in fields.items():
            table[i, getattr(rows.P, name)] = value
        table[i, rows.P.rows : rows.P.rows + t.dim] = t._rows
    return table


def box_records(limits: Sequence[object], nv: int, keep: list) -> tuple[np.ndarray, list]:
    """The box limits' records for :func:`~qpik.compiled.rows.write_box`, in the given
    (priority) order, and per limit its box: the constant one (a :class:`Box`), or its
    kind, when it is written into rows ``2k, 2k + 1`` of a per-tick buffer."""
    width = len(rows.BOX_FIELDS) - 1 + 2 * nv
    table = np.zeros((len(limits), width), dtype=np.int64)
    dynamic: list = []
    for i, limit in enumerate(limits):
        rec = table[i]
        keep.append(limit)
        if type(limit) is VelocityLimit:
            rec[rows.B.kind] = 0
            rec[rows.B.lower] = address(limit._box.lower)
            rec[rows.B.upper] = address(limit._box.upper)
            dynamic.append(limit._box)
            continue
        k = sum(1 for d in dynamic if not isinstance(d, Box))
        rec[rows.B.lower], rec[rows.B.upper] = 2 * k, 2 * k + 1  # buffer rows
        if type(limit) is AccelerationLimit:
            rec[rows.B.kind], rec[rows.B.a] = 3, address(limit.limits)
        else:
            limit = cast(ConfigurationLimit, limit)
            rec[rows.B.kind] = 1 if limit._dense else 2
            n, first = len(limit.q_min), rows.B.dofs
            rec[rows.B.n] = n
            rec[rows.B.a], rec[rows.B.b] = address(limit.q_min), address(limit.q_max)
            rec[first : first + n] = limit.dof_indices
            rec[first + n : first + 2 * n] = limit.qpos_indices
        dynamic.append(limit.kind)
    return table, dynamic


def frame_record(t: FrameTask, row0: int, data: object, nv: int, keep: list) -> list[int]:
    """A bound :class:`~qpik.FrameTask`'s record for :func:`~qpik.compiled.rows.frame_rows`
    (its rows from row ``row0`` of the problem, its pose read from ``data``); the arrays
    whose addresses it holds are appended to ``keep``, which must outlive it."""
    pos_attr, mat_attr = POSE[t.frame_type]
    scratch = [np.zeros(6 * nv), np.zeros(3 * nv), np.zeros(6), np.zeros(4), np.zeros(9)]
    weights = np.ascontiguousarray(t._weights, dtype=np.float64)
    keep += [*scratch, weights, t]
    direct = (
        t.dim in (3, 6) and t._rows_slice == slice(0, t.dim) and bool(np.all(t._weights == 1.0))
    )
    kept = [int(r) for r in t._rows] + [0] * (6 - t.dim)
    fields = dict(
        kind=FRAME_KINDS[t.frame_type], id=t._fid, row0=row0, dim=t.dim,
        rotation=int(t._use_rotation), direct=int(direct),
        pos=address(getattr(data, pos_attr)[t._fid]),
        mat=address(getattr(data, mat_attr)[t._fid]), p_d=address(t._p_d),
        quat_d=address(t._quat_d), velocity=address(t._velocity), weights=address(weights),
        jac=address(scratch[0]), jacr_raw=address(scratch[1]), v=address(scratch[2]),
        quat=address(scratch[3]), jr_inv=address(scratch[4]),
    )  # fmt: skip
    record = [0] * rows.FRAME_WIDTH
    for name, value in fields.items():
        record[getattr(rows.F, name)] = int(value)
    record[rows.F.rows : rows.F.rows + 6] = kept
    return record
