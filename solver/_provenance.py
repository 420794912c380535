"""What identifies the compiled solver: a digest of every ``solver/*.py`` source and of the toolchain.

numba's on-disk cache keys a kernel on its own file's modification time only: it does not notice a change in a
function it inlined from another file, nor a change of the LLVM options of :mod:`solver._vectorize`.  The digest
covers all of them (the options live in a ``solver/*.py`` file), plus the numba and llvmlite versions, so it
changes whenever a compiled kernel could.  It names the solver in provenance (stores, resume hashes) and decides
when the solver's cache entries are stale.
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path

SOLVER_DIR = Path(__file__).resolve().parent


@lru_cache(maxsize=1)
def source_digest() -> str:
    """16 hex digits of SHA-256 over the solver's sources (by name) and the numba / llvmlite versions."""
    import llvmlite
    import numba

    h = hashlib.sha256()
    for path in sorted(SOLVER_DIR.glob("*.py")):
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    h.update(f"numba {numba.__version__} llvmlite {llvmlite.__version__}".encode())
    return h.hexdigest()[:16]
