"""The solvers the simulator hands to scipy's solve_ivp, by method name.

"BDF" is scipy's BDF, step for step, with its two linear-algebra helpers calling LAPACK's
getrf and getrs directly: what scipy.linalg.lu_factor and lu_solve call, with their checks
and errors, without the per-call work of their wrappers (argument validation, batching,
looking the LAPACK routine up again). On a plant's 50 states that work cost some 70 µs of
the 90 µs a solve took, and BDF solves three to four times per step. The numbers are the
same bit for bit (tests/unit/mechanics/test_solvers.py); the other methods are scipy's own.
"""

from __future__ import annotations

from functools import cache
from typing import Any
from warnings import warn

import numpy as np
import scipy


@cache
def lapack_bdf() -> type:
    """scipy's BDF, its LU factorisation and solve made straight to LAPACK (defined on first
    use: scipy loads its subpackages when they are used, and the command line starts
    without its solvers)."""

    class LapackBDF(scipy.integrate.BDF):  # type: ignore[misc]
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            if scipy.sparse.issparse(self.J) or not hasattr(self, "solve_lu"):
                return  # a sparse Jacobian, or a scipy whose BDF no longer has the helpers
            getrf, getrs = scipy.linalg.get_lapack_funcs(("getrf", "getrs"), (self.I,))

            def lu(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
                self.nlu += 1
                if not np.isfinite(A).all():  # as lu_factor's check_finite
                    raise ValueError("array must not contain infs or NaNs")
                lu_, piv, info = getrf(A, overwrite_a=True)
                if info < 0:
                    raise ValueError(
                        f"illegal value in {-info}th argument of internal getrf (lu_factor)"
                    )
                if info > 0:
                    warn(f"Diagonal number {info} is exactly zero. Singular matrix.",
                         scipy.linalg.LinAlgWarning, stacklevel=2)  # fmt: skip
                return lu_, piv

            def solve_lu(LU: tuple[np.ndarray, np.ndarray], b: np.ndarray) -> np.ndarray:
                if not np.isfinite(b).all():  # as lu_solve's check_finite
                    raise ValueError("array must not contain infs or NaNs")
                x, info = getrs(LU[0], LU[1], b, overwrite_b=True)
                if info != 0:
                    raise ValueError(f"illegal value in {-info}th argument of internal gesv|posv")
                return np.asarray(x)

            self.lu, self.solve_lu = lu, solve_lu

    return LapackBDF


SOLVERS = {"BDF": lapack_bdf}  # the methods that are ours, by name


def solver(method: str) -> str | type:
    """What solve_ivp takes for this method name: a class of ours, else the name."""
    make = SOLVERS.get(method)
    return method if make is None else make()
