"""One OSQP problem, set up once and re-solved with new values every frame: the FSW's one door to OSQP.

The problems of the loop (allocation at 100 Hz, the attitude MPC at 50 Hz, the landing plans at 10 Hz) are
small, so OSQP's Python wrapper costs as much as its C solve: per update and solve it clamps the bounds,
keeps a cache for its derivatives (which the FSW never takes) and copies every field of the solver's info
into a new namespace (about 20 of a 35 us round trip for the allocator's 10-variable QP). The session sets
the problem up through the public API, then updates and solves through the compiled solver the wrapper
holds, with the same arguments the wrapper would pass it, and reads only the info the FSW uses: the same
C calls on the same data, so the same iterates to the bit (tests/fsw/test_osqp_session.py). If an OSQP
release no longer holds such a solver, the session uses the public API instead.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp

# OSQP's infinity: the wrapper clamps bounds to it before they reach C, and so does the session.
OSQP_INFTY = 1.0e30
_COMPILED_CALLS = ("update_data_vec", "update_data_mat", "solve", "warm_start", "info", "solution")
_NON_CONVEX = int(osqp.SolverStatus.OSQP_NON_CVX)  # an enum's lookup costs a microsecond a solve


@dataclass(frozen=True, slots=True)
class QpSolution:
    x: np.ndarray | None  # the primal iterate (a fresh array), None when OSQP returned none
    status_val: int  # osqp.SolverStatus
    status: str
    iterations: int
    run_time_s: float  # OSQP's own timing of the solve (its update of the factorisation included)
    prim_res: float
    obj_val: float


class OsqpSession:
    def __init__(
        self,
        P: sp.csc_matrix,
        q: np.ndarray,
        A: sp.csc_matrix,
        l: np.ndarray,  # noqa: E741 - OSQP's own name for the lower bounds
        u: np.ndarray,
        **settings: Any,
    ) -> None:
        self._public = osqp.OSQP()
        self._public.setup(P=P, q=q, A=A, l=l, u=u, **settings)
        compiled = getattr(self._public, "_solver", None)
        self._compiled = compiled if all(hasattr(compiled, name) for name in _COMPILED_CALLS) else None

    @property
    def compiled(self) -> bool:
        """True when updates and solves skip the Python wrapper (every OSQP 1.x so far)."""
        return self._compiled is not None

    def update(
        self,
        *,
        q: np.ndarray | None = None,
        l: np.ndarray | None = None,  # noqa: E741
        u: np.ndarray | None = None,
        Px: np.ndarray | None = None,
        Ax: np.ndarray | None = None,
    ) -> None:
        """New values in the pattern set up (matrices: CSC data in the set-up order) and new vectors."""
        solver = self._compiled
        if solver is None:
            values = {"q": q, "l": l, "u": u, "Px": Px, "Ax": Ax}
            self._public.update(**{k: v for k, v in values.items() if v is not None})
            return
        if l is not None:
            l = np.maximum(l, -OSQP_INFTY)  # noqa: E741
        if u is not None:
            u = np.minimum(u, OSQP_INFTY)
        if q is not None or l is not None or u is not None:
            solver.update_data_vec(q=q, l=l, u=u)
        if Px is not None or Ax is not None:
            solver.update_data_mat(P_x=Px, P_i=None, A_x=Ax, A_i=None)

    def update_clamped(self, *, q: np.ndarray, l: np.ndarray, u: np.ndarray) -> None:  # noqa: E741
        """New vectors whose bounds the caller has already clamped to +-OSQP_INFTY (as `update` would)."""
        solver = self._compiled
        if solver is None:
            self._public.update(q=q, l=l, u=u)
        else:
            solver.update_data_vec(q=q, l=l, u=u)

    def warm_start(self, x: np.ndarray | None = None, y: np.ndarray | None = None) -> None:
        self._public.warm_start(x=x, y=y)

    def solve(self) -> QpSolution:
        """Solve from the last iterate (when warm starting is on); a failed solve is a status, never raised."""
        solver = self._compiled
        if solver is None:
            result = self._public.solve(raise_error=False)
            info, x = result.info, result.x
        else:
            solver.solve()
            info, x = solver.info, solver.solution.x
        status_val = int(info.status_val)
        non_convex = status_val == _NON_CONVEX
        return QpSolution(
            x=None if x is None else np.asarray(x, dtype=float),
            status_val=status_val,
            status=str(info.status),
            iterations=int(info.iter),
            run_time_s=float(info.run_time),
            prim_res=float(info.prim_res),
            obj_val=float("nan") if non_convex else float(info.obj_val),
        )
