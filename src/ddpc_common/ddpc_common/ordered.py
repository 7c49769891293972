"""Matrix products summed in one order on every CPU.

``a @ b`` on float arrays goes to the BLAS numpy was built with. OpenBLAS picks a kernel for the CPU
at run time, and kernels for different CPUs sum in different orders, with or without fused multiply-add,
so the last bit of a product depends on the machine. The adaptive loop amplifies such a bit to a percent
of Table 2 within a few samples (docs/control-quality.md, "Where the MPC's sensitivity comes from").
``np.einsum`` without ``optimize`` runs numpy's own loops, compiled once for the baseline instruction
set: one summation order, the same bits on every CPU that runs the same numpy build.
"""

from __future__ import annotations

import numpy as np

_SUBSCRIPTS = {(1, 1): "i,i->", (1, 2): "i,ij->j", (2, 1): "ij,j->i", (2, 2): "ij,jk->ik", (3, 2): "bij,jk->bik"}


def matmul(a, b) -> np.ndarray:
    """``a @ b`` for 1-d and 2-d operands (and a stack of matrices times one), in a CPU-independent order."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    subscripts = _SUBSCRIPTS.get((a.ndim, b.ndim))
    if subscripts is None:
        raise ValueError(f"matmul of operands with {a.ndim} and {b.ndim} dimensions: valid are 1-d or 2-d "
                         "(and 3-d times 2-d)")
    return np.einsum(subscripts, a, b)
