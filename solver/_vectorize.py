"""LLVM settings that let the kernels' loops vectorise; imported before any kernel is compiled.

A loop that reads many rows of a few arrays and writes several rows of another needs one runtime overlap check
per pair of (written, read) pointer groups, because LLVM cannot prove that numba's array arguments do not alias.
Its defaults give up at 8 checks (``-runtime-memory-check-threshold``) and, for the loop vectoriser, at 128
(``-vectorize-memory-check-threshold``); the row-sweep kernels need a few hundred, which cost a few hundred
instructions per row against thousands saved.  Raising only the first threshold changes nothing (tried: the
second one then refuses), so both are raised.  The settings are process-wide and only ever allow more
vectorisation.  With the flat scratch layout of :mod:`solver.row_sweep` the loops need far fewer checks, and
with numba 0.68.1 they vectorise with LLVM's defaults too (``docs/kernels.md``); the raised limits stay as the
margin for a loop that reads more pointer groups.  ``tests/test_compiled.py`` fails if the first-order loops
stop vectorising, whatever the reason, and :mod:`solver._jit_cache` discards cached kernels compiled under other
settings or sources.
"""

import llvmlite.binding as _llvm

_llvm.set_option("runout", "-runtime-memory-check-threshold=512")
_llvm.set_option("runout", "-vectorize-memory-check-threshold=2048")
