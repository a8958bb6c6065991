"""The WBC's QP assembled directly: the problem ``mink.build_ik`` builds, without its per-tick generic machinery.

The problem is fixed at construction (which tasks, limits and equalities, their costs, the model), so:

- objective ``H = W^T W + (damping + mu) I``, ``c = -w^T W`` from one preallocated ``W`` with every task's
  weighted Jacobian in mink's order: the tasks with a configuration-dependent Jacobian (the SE(3) frame tasks,
  CoM-over-base) overwrite their rows, the posture tasks' rows (identity Jacobians) are constant and only their
  weighted errors change; the same product on the same numbers as mink, so ``H`` and ``c`` are bit-identical;
- inequalities: each limit's rows (ours, ``services.wbc.limits``, or any mink ``Limit``) are copied into one
  preallocated constraint matrix sized for the most rows the limits can have (the self-collision limit's rows
  vary: at most one per pair); the equality rows (frozen DoFs, the upright sum, the frozen neck) follow them;
- daqp is called directly with that stacked matrix, the same arguments qpsolvers' daqp interface passes
  (``tests/wbc/test_qp.py`` checks matrices and solutions against ``mink.build_ik`` / ``mink.solve_ik`` to 1e-9
  on random configurations). Other solvers go through ``qpsolvers.solve_problem`` with the assembled matrices.

mink still owns the model, the kinematics (``Configuration``) and every task's error and Jacobian.
"""

from __future__ import annotations

from collections.abc import Sequence
from ctypes import c_int
from dataclasses import dataclass
from typing import Any

import mink
import numpy as np
import qpsolvers
from mink.limits import Limit
from numpy.typing import NDArray

from services.wbc.limits import BaseVelocityLimit, JointBoxLimit, SelfCollisionLimit, TorsoOverBaseLimit
from services.wbc.tasks import CurrentPostureTask, NominalPostureTask

F64 = NDArray[np.float64]
NO_LOWER = -1e30  # daqp's "unbounded below" (what qpsolvers passes)
C_INT = np.dtype(c_int)  # daqp's row sense type (resolved once: np.zeros(dtype=c_int) converts the ctype per call)


@dataclass(frozen=True)
class QpMatrices:
    """One tick's QP ``min 1/2 x^T H x + c^T x  s.t.  G x <= h, A x = b`` (views into the assembler's buffers:
    valid until its next ``assemble``)."""

    H: F64
    c: F64
    G: F64
    h: F64
    A: F64
    b: F64


def limit_rows(limit: Limit) -> int:
    """The most rows a limit of this QP returns in one tick."""
    if isinstance(limit, (JointBoxLimit, BaseVelocityLimit)):
        return int(limit._G.shape[0])
    if isinstance(limit, TorsoOverBaseLimit):
        return 4
    if isinstance(limit, SelfCollisionLimit):
        return len(limit.geom_id_pairs)  # at most one row per pair
    raise TypeError(f"no row bound for limit {type(limit).__name__}: the direct QP assembly does not know it")


class QpAssembler:
    """Assembles and solves the QP of one fixed set of tasks, limits and equality constraints."""

    def __init__(
        self,
        nv: int,
        tasks: Sequence[mink.Task],
        limits: Sequence[Limit],
        constraints: Sequence[mink.Task],
        damping: float,
        max_limit_rows: Sequence[int],
    ) -> None:
        """``max_limit_rows[i]``: the most rows ``limits[i]`` can return."""
        if len(max_limit_rows) != len(limits):
            raise ValueError("max_limit_rows needs one entry per limit")
        self.nv = nv
        self.damping = float(damping)
        self.tasks = list(tasks)
        self.limits = list(limits)
        self.constraints = list(constraints)
        # W stacks every task's weighted Jacobian in task order, as mink does, so that H = W^T W is computed by
        # the same operation on the same numbers (bit-identical to mink); the posture tasks' blocks are constant.
        self._blocks: list[tuple[int, int, bool]] = []  # (first row, rows, posture)
        r = 0
        for t in self.tasks:
            k = int(np.size(t.cost))
            self._blocks.append((r, k, isinstance(t, NominalPostureTask)))
            r += k
        self._W = np.zeros((r, nv))
        self._w = np.zeros(r)
        #: Blocks whose weighted error is a constant (C_current: zero error, gain 0), written once with the
        #: very expression ``assemble`` evaluates for the other posture blocks, so the bits are the same.
        self._constant: set[int] = set()
        for i, (t, (r0, k, posture)) in enumerate(zip(self.tasks, self._blocks, strict=True)):
            if posture:
                self._W[r0 : r0 + k] = np.asarray(t.cost, dtype=np.float64)[:, None] * np.eye(nv)
            if isinstance(t, CurrentPostureTask) and t.lm_damping == 0.0:
                self._w[r0 : r0 + k] = t.cost * (-t.gain * t.compute_error(None))  # type: ignore[arg-type]
                self._constant.add(i)
        self._H = np.zeros((nv, nv))
        self._H_diag = np.einsum("ii->i", self._H)  # a writable view of H's diagonal
        self._c = np.zeros(nv)
        self._m_eq = sum(int(np.size(t.cost)) for t in self.constraints)
        self._m_ineq_max = int(sum(max_limit_rows))
        self._Atot = np.zeros((self._m_ineq_max + self._m_eq, nv))  # inequality rows, then equality rows
        self._bup = np.zeros(self._m_ineq_max + self._m_eq)
        self._blow = np.full(self._m_ineq_max + self._m_eq, NO_LOWER)
        self._m_ineq = 0

    # ---------------------------------------------------------------------------------------------- assembly
    def assemble(self, configuration: mink.Configuration, dt: float) -> QpMatrices:
        W, w = self._W, self._w
        mu_total = 0.0
        for i, (task, (r0, k, posture)) in enumerate(zip(self.tasks, self._blocks, strict=True)):
            if i in self._constant:
                continue  # its rows of W and w never change; its LM term is lm_damping (0) x ... = 0
            if posture:  # identity Jacobian: only the weighted error changes (mink's _weighted_residual)
                we = task.cost * (-task.gain * task.compute_error(configuration))
                w[r0 : r0 + k] = we
                mu_total += task.lm_damping * float(we @ we)
            else:
                Wt, wt, mu = task.compute_qp_residual(configuration)
                W[r0 : r0 + k] = Wt
                w[r0 : r0 + k] = wt
                mu_total += mu
        H, c = self._H, self._c
        np.matmul(W.T, W, out=H)
        np.matmul(w, W, out=c)
        np.negative(c, out=c)
        self._H_diag += self.damping + mu_total
        A, bup = self._Atot, self._bup
        m = 0
        for limit in self.limits:
            cons = limit.compute_qp_inequalities(configuration, dt)
            if cons.inactive:
                continue
            assert cons.G is not None and cons.h is not None
            k = cons.h.shape[0]
            if m + k > self._m_ineq_max:
                raise RuntimeError(f"{type(limit).__name__} returned more rows than the assembler holds")
            A[m : m + k] = cons.G
            bup[m : m + k] = cons.h
            m += k
        self._m_ineq = m
        e = m
        for task in self.constraints:
            J = task.compute_jacobian(configuration)
            k = J.shape[0]
            A[e : e + k] = J
            bup[e : e + k] = -task.gain * task.compute_error(configuration)
            e += k
        return QpMatrices(H=H, c=c, G=A[:m], h=bup[:m], A=A[m:e], b=bup[m:e])

    # ---------------------------------------------------------------------------------------------- solving
    def solve(self, qp: QpMatrices, dt: float, solver: str, **kwargs: Any) -> F64 | None:
        """The velocity ``v = dq / dt`` of the QP's solution, or None if the solver finds none."""
        if solver == "daqp":
            import daqp

            m, e = self._m_ineq, self._m_ineq + qp.b.shape[0]
            sense = np.zeros(e, dtype=C_INT)  # fresh per call: daqp writes the active set into it
            sense[m:] = 5  # equality rows
            x, _, exitflag, _ = daqp.solve(
                qp.H, qp.c, self._Atot[:e], self._bup[:e], self._blow[:e], sense, primal_start=None, **kwargs
            )
            if exitflag <= 0:
                return None
        else:
            G, h = (qp.G, qp.h) if qp.h.size else (None, None)
            A, b = (qp.A, qp.b) if qp.b.size else (None, None)
            problem = qpsolvers.Problem(qp.H, qp.c, G, h, A, b)
            res = qpsolvers.solve_problem(problem, solver=solver, **kwargs)
            if not res.found or res.x is None:
                return None
            x = res.x
        return np.asarray(x, dtype=np.float64) / dt
