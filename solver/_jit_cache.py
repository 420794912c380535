"""Clear the solver's numba cache entries when any solver source or the toolchain changed; runs on import.

numba's on-disk cache (``cache=True`` on every kernel) keys an entry on the source of the kernel's own file and
on the numba version.  It does not notice a change in a function inlined from another file (the
``inline="always"`` functions of :mod:`solver.riemann`, compiled into the kernels of :mod:`solver.row_sweep`),
nor a change of the LLVM options of :mod:`solver._vectorize`: a checkout whose ``riemann.py`` changed would run
the old kernel, silently.  So a stamp file beside the entries records :func:`solver._provenance.source_digest`
(every ``solver/*.py`` and the numba / llvmlite versions) of the sources that wrote them; when it differs from
the current digest, every solver entry (``*.nbi`` index and ``*.nbc`` data files of this Python) is deleted
before any kernel is loaded, and the new stamp is written.

The directory is the one numba itself picks for a kernel of this package, found with numba's own locators:
``__pycache__`` beside the sources, or ``$NUMBA_CACHE_DIR/solver_<sha1 of the source directory>`` when that
variable is set, or the user-wide cache directory when neither is writable (a read-only install).  That
directory holds the entries of ``solver/*.py`` files only, since numba keys it on the source directory.

Several processes (dask workers) may import at once: deleting tolerates files that vanished, the stamp is
written to a temporary file and renamed into place, and the stamp is written only after the deletions (a process
killed in between leaves the old stamp, so the next import deletes again).  A process that imported the old
sources before they changed and compiles a kernel after another process cleared the cache still writes an old
entry; restart long-lived workers after changing the solver.  Nothing here raises: with no writable cache
directory numba does not cache either, and any other failure leaves a warning and the cache as it was.

Cost at import: the digest (reads the solver's sources), numba's writability probe of the directory, and one
small read.
"""

from __future__ import annotations

import logging
import os
import sys
import tempfile
import warnings

from ._provenance import source_digest

_log = logging.getLogger(__name__)

# The tag numba puts in its cache file names: "<module>.<qualname>-<line>.py311.nbi" / ".py311.<n>.nbc".
PY_TAG = "py%d%d%s" % (sys.version_info[0], sys.version_info[1], getattr(sys, "abiflags", ""))
STAMP_NAME = f"runout-solver.{PY_TAG}.stamp"
ENTRY_SUFFIXES = (".nbi", ".nbc")


def _anchor():
    """A function of this package's directory, for numba's cache locators (never compiled)."""


def cache_dir() -> str | None:
    """The directory numba caches this package's kernels in, created as numba would; None if there is none.

    Asks numba's own locator chain (``NUMBA_CACHE_DIR``, then ``__pycache__``, then the user-wide cache
    directory; or ``NUMBA_CACHE_LOCATOR_CLASSES``), with a function of this file, which lies in the same
    directory as every kernel's file.  None when no locator has a writable directory (numba then cannot cache
    these kernels at all)."""
    from numba.core.caching import CompileResultCacheImpl

    try:
        impl = CompileResultCacheImpl(_anchor)
    except RuntimeError:          # "cannot cache function ...: no locator available"
        return None
    return impl.locator.get_cache_path()


def is_entry(name: str) -> bool:
    """Whether ``name`` is a numba index or data file of this Python (other Pythons keep their own stamps)."""
    return name.endswith(ENTRY_SUFFIXES) and f".{PY_TAG}." in name


def read_stamp(directory: str) -> str | None:
    try:
        with open(os.path.join(directory, STAMP_NAME), encoding="ascii") as f:
            return f.read().strip()
    except (FileNotFoundError, UnicodeDecodeError):
        return None


def _write_stamp(directory: str, digest: str) -> None:
    fd, tmp = tempfile.mkstemp(prefix=STAMP_NAME + ".", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "w", encoding="ascii") as f:
            f.write(digest + "\n")
        os.replace(tmp, os.path.join(directory, STAMP_NAME))
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def refresh(directory: str, digest: str) -> int | None:
    """Make the solver entries in ``directory`` belong to ``digest``: None if the stamp already says so, else
    delete every entry (missing stamp included: the entries' sources are unknown), write the stamp and return
    how many files were deleted.  Index files go first, so a concurrent reader finds no index rather than an
    index without its data (numba treats both as a miss)."""
    if read_stamp(directory) == digest:
        return None
    try:
        names = os.listdir(directory)
    except FileNotFoundError:
        names = []
    deleted = 0
    for name in sorted((n for n in names if is_entry(n)), key=lambda n: not n.endswith(".nbi")):
        try:
            os.unlink(os.path.join(directory, name))
            deleted += 1
        except FileNotFoundError:     # another process got there first
            pass
    _write_stamp(directory, digest)
    return deleted


def check() -> None:
    """Clear stale solver entries from numba's cache; called once, on import of :mod:`solver`."""
    try:
        directory = cache_dir()
        if directory is None:
            return
        deleted = refresh(directory, source_digest())
    except Exception as exc:  # noqa: BLE001  (a cache check must never stop the solver from importing)
        warnings.warn(f"runout: could not check numba's cache of the solver for stale kernels ({exc!r}); "
                      "if a solver source changed, delete the solver's *.nbi / *.nbc cache files by hand",
                      RuntimeWarning, stacklevel=2)
        return
    if deleted:
        _log.info("solver sources changed: deleted %d stale numba cache files in %s", deleted, directory)


check()
