"""The compiled solver: no stale kernel is ever loaded from numba's cache, and the first-order step's loops and
the second-order update's vectorise.

Both properties live below the Python the other tests see: a stale kernel or a loop that lost its vector
instructions still gives plausible numbers.  Everything that compiles runs in a subprocess with a cache of its
own (``NUMBA_CACHE_DIR`` in a temporary directory, or a copy of the package), so these tests neither read nor
write the checkout's cache.
"""

from __future__ import annotations

import json
import os
import platform
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _run(script: str, *args: str, pythonpath: Path, cache_dir: Path | None = None, extra_env=None,
         timeout: float = 600) -> dict:
    """Run ``script`` in a fresh interpreter that imports ``solver`` from ``pythonpath``; its last stdout line
    is JSON."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(pythonpath)
    env.pop("NUMBA_CACHE_DIR", None)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    env.update(extra_env or {})
    proc = subprocess.run([sys.executable, "-c", script, *args], env=env, cwd=str(pythonpath),
                          capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"subprocess failed:\n{proc.stdout}\n{proc.stderr}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


# --------------------------------------------------------------------------------------------------------------
# Stale cache entries
# --------------------------------------------------------------------------------------------------------------

# Appended to the copied riemann.py: an inline-always function (like hllc) whose value the test changes.
RIEMANN_TAIL = '''

from numba import njit as _probe_njit


@_probe_njit(cache=True, error_model="numpy", inline="always")
def _stale_probe_value():
    return {value}
'''

# A cached kernel in another file of the package that inlines it, as the row sweep inlines hllc.
PROBE_MODULE = '''\
from numba import njit

from .riemann import _stale_probe_value


@njit(cache=True, error_model="numpy")
def probe(x):
    return x * _stale_probe_value()
'''

PROBE_SCRIPT = '''
import json, os, sys
import solver
from solver import _jit_cache as jc
from solver._provenance import source_digest
from solver._stale_probe import probe
assert os.path.realpath(solver.__file__).startswith(os.path.realpath(sys.argv[1])), solver.__file__
d = jc.cache_dir()
value = probe(1.0)
print(json.dumps({"value": value, "dir": d, "digest": source_digest(), "stamp": jc.read_stamp(d),
                  "files": sorted(os.listdir(d)), "hits": sum(probe.stats.cache_hits.values())}))
'''


def _package(tmp_path: Path, clearing: bool = True) -> tuple[Path, Path]:
    """A copy of the solver package (without its cache) plus the probe; ``clearing=False`` imports the
    stale-cache module but never runs its check.  Returns (directory for PYTHONPATH, copied riemann.py)."""
    root = tmp_path / "pkg"
    pkg = root / "solver"
    shutil.copytree(REPO / "solver", pkg, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    (pkg / "_stale_probe.py").write_text(PROBE_MODULE)
    riemann = pkg / "riemann.py"
    riemann.write_text(riemann.read_text() + RIEMANN_TAIL.format(value="1.0"))
    if not clearing:
        jc = pkg / "_jit_cache.py"
        text = jc.read_text()
        assert text.endswith("\ncheck()\n")
        jc.write_text(text[: -len("check()\n")])
    return root, riemann


def _change_riemann(riemann: Path) -> None:
    """Change the inlined function's result, keeping every line number (numba's cache names carry them)."""
    text = riemann.read_text()
    assert text.endswith("return 1.0\n")
    riemann.write_text(text[: -len("1.0\n")] + "2.0\n")


def _probe_entries(files) -> list[str]:
    return [f for f in files if f.startswith("_stale_probe.probe-") and f.endswith((".nbi", ".nbc"))]


@pytest.mark.parametrize("where", ["pycache", "NUMBA_CACHE_DIR", "user-wide"])
def test_a_change_in_an_inlined_function_clears_the_cached_kernels(tmp_path, where):
    """numba keys ``probe``'s cache entry on ``_stale_probe.py`` only; the change is in ``riemann.py``.

    Without the clearing the third run loads the stale kernel and gets 1.0 (shown by the next test); with it,
    the stamp changes, the old entries go and the kernel is compiled again from the new source.  Covers the
    places numba caches in: ``__pycache__`` beside the sources, ``$NUMBA_CACHE_DIR/solver_<hash>``, and the
    user-wide directory numba falls back to when ``__pycache__`` is not writable (forced here with numba's
    ``NUMBA_CACHE_LOCATOR_CLASSES``, since a test running as root cannot make a directory read-only)."""
    root, riemann = _package(tmp_path)
    cache = tmp_path / "numba-cache" if where == "NUMBA_CACHE_DIR" else None
    user = {"NUMBA_CACHE_LOCATOR_CLASSES": "UserWideCacheLocator", "XDG_CACHE_HOME": str(tmp_path / "xdg")}
    run = dict(pythonpath=root, cache_dir=cache, extra_env=user if where == "user-wide" else None)

    first = _run(PROBE_SCRIPT, str(root), **run)
    d = Path(first["dir"])
    if where == "pycache":
        assert d == root / "solver" / "__pycache__"
    else:
        assert d.parent == (cache or tmp_path / "xdg" / "numba") and d.name.startswith("solver_")
    assert first["value"] == 1.0
    assert first["stamp"] == first["digest"]
    assert _probe_entries(first["files"]), "numba wrote no cache entry where _jit_cache looks for it"
    # Files the clearing must leave alone: another Python's entries (they have a stamp of their own) and
    # anything that is not a numba entry.
    (d / "_stale_probe.probe-9.py27.nbi").write_bytes(b"other python")
    (d / "notes.txt").write_text("not an entry")

    second = _run(PROBE_SCRIPT, str(root), **run)
    assert second["value"] == 1.0
    assert second["hits"] == 1, "an unchanged package must load its kernels from the cache"
    assert second["stamp"] == first["stamp"]

    _change_riemann(riemann)
    third = _run(PROBE_SCRIPT, str(root), **run)
    assert third["digest"] != first["digest"]
    assert third["stamp"] == third["digest"]
    assert third["hits"] == 0, "the kernel was loaded from a cache entry of the old sources"
    assert third["value"] == 2.0, "a stale kernel ran: the change in riemann.py did not reach it"
    assert _probe_entries(third["files"]), "the kernel compiled from the new sources was not cached again"
    assert (d / "_stale_probe.probe-9.py27.nbi").exists() and (d / "notes.txt").exists()
    assert not [f for f in third["files"] if f.endswith(".tmp")], "a temporary stamp file was left behind"


def test_without_the_clearing_numba_runs_the_stale_kernel(tmp_path):
    """The premise of the test above, and proof that it fails when the clearing is disabled: the same steps
    with ``_jit_cache.check()`` never called run the old kernel after ``riemann.py`` changed.  (Should a future
    numba track inlined files itself, this test fails and the clearing becomes a second line of defence.)"""
    root, riemann = _package(tmp_path, clearing=False)
    run = dict(pythonpath=root, cache_dir=tmp_path / "numba-cache")
    assert _run(PROBE_SCRIPT, str(root), **run)["value"] == 1.0
    _change_riemann(riemann)
    stale = _run(PROBE_SCRIPT, str(root), **run)
    assert stale["hits"] == 1 and stale["value"] == 1.0


def test_processes_importing_at_once_after_a_change(tmp_path):
    """Several workers import a changed package at the same moment: none fails, all run the new kernel, and
    one stamp of the new sources is left (no temporary files)."""
    root, riemann = _package(tmp_path)
    cache = tmp_path / "numba-cache"
    _run(PROBE_SCRIPT, str(root), pythonpath=root, cache_dir=cache)
    _change_riemann(riemann)
    env = dict(os.environ, PYTHONPATH=str(root), NUMBA_CACHE_DIR=str(cache))
    procs = [subprocess.Popen([sys.executable, "-c", PROBE_SCRIPT, str(root)], env=env, cwd=str(root),
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(3)]
    results = []
    for p in procs:
        out, err = p.communicate(timeout=600)
        assert p.returncode == 0, err
        results.append(json.loads(out.strip().splitlines()[-1]))
    assert all(r["value"] == 2.0 for r in results)
    d = Path(results[0]["dir"])
    stamps = list(d.glob("*.stamp"))
    assert len(stamps) == 1 and stamps[0].read_text().strip() == results[0]["digest"]
    assert not list(d.glob("*.tmp"))


def test_refresh_deletes_only_this_pythons_numba_entries(tmp_path):
    from solver import _jit_cache as jc

    tag = jc.PY_TAG
    mine = [f"row_sweep._faces-229.{tag}.nbi", f"row_sweep._faces-229.{tag}.1.nbc",
            f"riemann.hllc-52.{tag}.nbi", f"gone_module.f-1.{tag}.2.nbc"]
    others = ["row_sweep._faces-229.py27.nbi", "row_sweep.cpython-311.pyc", "README", f"x.{tag}.nbi.tmp.ab12"]
    for name in mine + others:
        (tmp_path / name).write_bytes(b"x")

    assert jc.refresh(str(tmp_path), "aaaa") == len(mine)          # no stamp: the entries' sources are unknown
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(others + [jc.STAMP_NAME])
    assert jc.read_stamp(str(tmp_path)) == "aaaa"

    (tmp_path / mine[0]).write_bytes(b"x")
    assert jc.refresh(str(tmp_path), "aaaa") is None               # fresh: one read, nothing touched
    assert (tmp_path / mine[0]).exists()
    assert jc.refresh(str(tmp_path), "bbbb") == 1                  # stale stamp
    assert not (tmp_path / mine[0]).exists() and jc.read_stamp(str(tmp_path)) == "bbbb"


def test_refresh_tolerates_entries_vanishing(tmp_path, monkeypatch):
    """Another process deleting the same entries first is not an error."""
    from solver import _jit_cache as jc

    name = f"row_sweep._faces-229.{jc.PY_TAG}.nbi"
    (tmp_path / name).write_bytes(b"x")
    real_unlink = os.unlink

    def raced_unlink(path, *a, **k):
        real_unlink(path, *a, **k)                                 # the other process wins the race
        raise FileNotFoundError(path)

    monkeypatch.setattr(jc.os, "unlink", raced_unlink)
    assert jc.refresh(str(tmp_path), "cccc") == 0
    assert jc.read_stamp(str(tmp_path)) == "cccc"


def test_check_never_raises(monkeypatch):
    """A read-only or otherwise unusable cache leaves a warning, not an import error."""
    from solver import _jit_cache as jc

    def read_only(directory, digest):
        raise PermissionError(13, "Permission denied", directory)

    monkeypatch.setattr(jc, "refresh", read_only)
    with pytest.warns(RuntimeWarning, match="stale kernels"):
        jc.check()
    monkeypatch.setattr(jc, "cache_dir", lambda: None)             # numba has no writable cache directory
    jc.check()


# --------------------------------------------------------------------------------------------------------------
# Vectorisation of the first-order loop
# --------------------------------------------------------------------------------------------------------------

# The row sweep's loops over a row: the gather, its coefficients, the vector face pass's two loops (with and
# without the static hold), the three loops of the update and the statistics: all of a first-order step's time
# but the scalar pass over walls and held faces.
VECTOR_KERNELS = ("_gather_row", "_coefficients_row", "_moving_faces", "_holding_faces", "_balance_row",
                  "_shear_row", "_resist_row", "_row_stats")
# Packed double-precision arithmetic on 256- or 512-bit registers (AT&T or Intel syntax).
_PACKED = re.compile(r"^\s*v(?:add|sub|mul|div|sqrt|max|min|fn?madd\d*|fn?msub\d*)pd\s[^\n#]*%?[yz]mm\d", re.M)
MIN_PACKED = 4   # the vectorised kernels have 12 (_row_stats) to 108 (_holding_faces) here (numba 0.68); scalar none


def function_bodies(asm: str) -> dict[str, str]:
    """The assembly of each function in a module's ``asm``, by symbol.

    A numba function's module also holds copies of the functions it calls, optimised again there; which copy
    runs depends on the process (the first definition of a symbol loaded wins, so a process that compiles the
    kernels runs each function's own compile, one that loads a caller from the cache runs the caller's copies).
    Counting the whole module would credit a loop with its callers' vector code."""
    parts = re.split(r"\n\t\.type\t([^,\n]+),@function\n", asm)
    return {parts[k]: parts[k + 1].split("\t.size\t")[0] for k in range(1, len(parts), 2)}


def packed_double_ops(asm: str) -> int:
    """How many packed double-precision arithmetic instructions on ymm / zmm registers ``asm`` contains."""
    return len(_PACKED.findall(asm))


# Packed double-precision compares on ymm / zmm: a loop of selects only (the contacts) has no packed arithmetic.
_PACKED_COMPARE = re.compile(r"^\s*vcmp\w*pd\s[^\n#]*%?[yz]mm\d", re.M)


def packed_double_compares(asm: str) -> int:
    return len(_PACKED_COMPARE.findall(asm))


def packed_arithmetic_or_compares(asm: str) -> int:
    """Packed double arithmetic and compares: a loop of selects only (the update's contacts) has no arithmetic."""
    return packed_double_ops(asm) + packed_double_compares(asm)


def vectorised(asm: str) -> bool:
    return packed_double_ops(asm) >= MIN_PACKED


def _host_has_avx2() -> bool:
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return False
    try:
        import llvmlite.binding as llvm

        return bool(llvm.get_host_cpu_features().get("avx2", False))
    except Exception:  # noqa: BLE001
        try:
            return " avx2" in Path("/proc/cpuinfo").read_text()
        except OSError:
            return False


# A short first-order run that compiles (or loads) the row sweep; the scripts below start with it.
FIRST_ORDER_RUN = textwrap.dedent('''
    import json, sys
    import numba
    import numpy as np
    from solver import Material, Scene, Terrain, row_sweep, simulate
    from studies.throughput import kernel_origin

    t = Terrain.plane(slope_deg=35.0, nx=40, ny=8, dx=0.01)
    h0 = np.zeros(t.shape)
    h0[2:6, 5:12] = 0.02
    r = simulate(Scene(t, depth=h0), Material(phi_bed=25, phi_int=35), t_end=0.05, order=1)
    assert r.steps > 0
''')

ASM_SCRIPT = FIRST_ORDER_RUN + textwrap.dedent('''

    def compiled(d, sigs):
        """(module assembly, symbol of the function) of each signature"""
        return [(d.inspect_asm(s), d.overloads[s].fndesc.mangled_name) for s in sigs]

    step = row_sweep.step_rows
    out = {"step_rows": [a for a, _ in compiled(step, step.signatures)], "origin": kernel_origin()}
    for name in sys.argv[1:]:
        d = getattr(row_sweep, name)
        sigs = list(d.signatures)
        rec = out[name] = {"production": compiled(d, sigs), "cache_hits": sum(d.stats.cache_hits.values())}
        # The same function and signatures compiled again, with numba's loop vectoriser on and then off:
        # the detector must tell the two apart, or the test above proves nothing.
        opts = {k: v for k, v in d.targetoptions.items() if k != "nopython"}
        for key, flag in (("copy_on", 1), ("copy_off", 0)):
            numba.config.LOOP_VECTORIZE = flag
            copy = numba.njit(**opts)(d.py_func)
            for s in sigs:
                copy.compile(s)
            rec[key] = compiled(copy, sigs)
    print(json.dumps(out))
''')


def own_code(compiled) -> list[str]:
    """The function's own assembly, per signature, from the script's (module assembly, symbol) pairs."""
    return [function_bodies(asm).get(symbol, "") for asm, symbol in compiled]


def _skip_unless_vector_host() -> None:
    """Skip where the vector instructions cannot be checked: not an x86-64 host with AVX2, or numba not
    compiling for this host's CPU."""
    if not _host_has_avx2():
        pytest.skip("vector instructions are checked on x86-64 hosts with AVX2 only")
    import numba

    if numba.config.DISABLE_JIT or (numba.config.CPU_NAME or "host") != "host":
        pytest.skip("numba does not compile for this host's CPU (NUMBA_DISABLE_JIT or NUMBA_CPU_NAME is set)")


@pytest.fixture(scope="module")
def kernel_asm(tmp_path_factory):
    _skip_unless_vector_host()
    cache = tmp_path_factory.mktemp("numba-cache")   # a fresh cache: the kernels compile here, not load
    return dict(_run(ASM_SCRIPT, *VECTOR_KERNELS, pythonpath=REPO, cache_dir=cache), cache=str(cache))


ORIGIN_SCRIPT = FIRST_ORDER_RUN + 'print(json.dumps({"origin": kernel_origin()}))\n'


def test_the_throughput_study_says_where_its_kernels_came_from(kernel_asm):
    """The process that compiled the step into a fresh cache says so; the next one on that cache loaded it."""
    assert kernel_asm["origin"] == "the first-order step was compiled in this process"
    later = _run(ORIGIN_SCRIPT, pythonpath=REPO, cache_dir=Path(kernel_asm["cache"]))
    assert later["origin"] == "the first-order step was loaded from numba's cache"


@pytest.mark.parametrize("name", VECTOR_KERNELS)
def test_first_order_loop_is_vectorised(kernel_asm, name):
    """Each loop of a first-order step is packed double arithmetic on ymm / zmm in the code both kinds of
    process run: its own compile (a process that compiles the kernels) and its copy in ``step_rows``'s module
    (a process that loads the step from the cache).

    Fails when numba or LLVM stops vectorising them (checked by hand: with ``NUMBA_LOOP_VECTORIZE=0`` in the
    environment the kernels compile to scalar code and this test fails; ``test_detector_sees_scalar_code``
    repeats that inside the test).  It also failed for the face pass's two loops while a helper that numba
    inlined read the rows, took a select in its arguments and stored the flux: only their copies in their
    callers' modules, optimised a second time, were vectorised, so the process that compiled them ran them
    at half speed."""
    rec = kernel_asm[name]
    assert rec["production"], f"row_sweep.{name} was never compiled by a first-order simulate"
    assert rec["cache_hits"] == 0
    counts = [packed_double_ops(a) for a in own_code(rec["production"])]
    assert all(n >= MIN_PACKED for n in counts), (
        f"row_sweep.{name} did not vectorise in its own compile: {counts} packed ymm/zmm double instructions "
        "per signature")
    in_step = function_bodies("".join(kernel_asm["step_rows"]))
    symbols = [symbol for _, symbol in rec["production"]]
    assert all(s in in_step for s in symbols), f"row_sweep.{name} is not a function of step_rows' module"
    copies = [packed_double_ops(in_step[s]) for s in symbols]
    assert all(n >= MIN_PACKED for n in copies), (
        f"row_sweep.{name}'s copy in step_rows' module is not vectorised: {copies} packed instructions")


@pytest.mark.parametrize("name", VECTOR_KERNELS)
def test_detector_sees_scalar_code(kernel_asm, name):
    """The same kernel compiled with the loop vectoriser off is scalar to the detector; compiled again with it
    on, it is vectorised: so the test above fails when vectorisation is lost."""
    rec = kernel_asm[name]
    assert all(vectorised(a) for a in own_code(rec["copy_on"]))
    off = own_code(rec["copy_off"])
    assert all(off) and not any(vectorised(a) for a in off), [packed_double_ops(a) for a in off]


# The loops of the second-order update (`solver.muscl.update`, every stage of both second-order steps): the flux
# balance, transverse shear, the contacts and friction, the test for a cell too fast, the start's dry-front speeds,
# the speed limit, and the statistics.  The store of a row into the new state (`_store_row`) is left out: selects and
# moves only, which LLVM's cost model keeps scalar.
UPDATE_LOOPS = ("_balance_row", "_shear_row", "_contact_row", "_friction_row", "_any_too_fast", "_start_speed_row",
                "_limit_row", "_row_stats")

# The tail of the scripts below: each function of the script's `module` named on the command line, its module's
# assembly and symbol per signature, into the script's `out`, printed as JSON.
_DUMP_NAMED = textwrap.dedent('''
    for name in sys.argv[1:]:
        d = getattr(module, name)
        out[name] = [(d.inspect_asm(s), d.overloads[s].fndesc.mangled_name) for s in d.signatures]
    print(json.dumps(out))
''')

UPDATE_ASM_SCRIPT = textwrap.dedent('''
    import json, sys
    import numpy as np
    from solver import Material, Scene, Terrain, muscl
    from solver.plan import initial_state, make_setup
    from solver.steppers import make_stepper

    t = Terrain.plane(slope_deg=35.0, nx=12, ny=6, dx=0.01)
    h0 = np.zeros(t.shape)
    h0[2:4, 3:8] = 0.02
    scene, mat = Scene(t, depth=h0), Material(phi_bed=25, phi_int=35)
    setup = make_setup(scene, mat, 2, split=True)
    state = initial_state(scene, mat, setup)
    stepper = make_stepper(setup, state)
    # updates called alone compile the update, not the rest of the step: an x sweep's with the sources, and
    # the closing stage of Heun's step, which runs the loop of the start's dry-front speeds
    stepper._update(state.q, state.q, stepper.qs, 0.0, 1e-4, (0, 6, 0, 12), True, True, False)
    stepper._update(state.q, state.q, stepper.qs, 0.5, 1e-4, (0, 6, 0, 12), True)
    u = muscl.update
    module, out = muscl, {"update": [u.inspect_asm(s) for s in u.signatures]}
''') + _DUMP_NAMED


@pytest.fixture(scope="module")
def update_asm(tmp_path_factory):
    _skip_unless_vector_host()
    return _run(UPDATE_ASM_SCRIPT, *UPDATE_LOOPS, pythonpath=REPO, cache_dir=tmp_path_factory.mktemp("numba-cache"))


@pytest.mark.parametrize("name", UPDATE_LOOPS)
def test_second_order_update_loop_is_vectorised(update_asm, name):
    """Each loop of the second-order update is packed double arithmetic or compares (the contacts are selects
    only) in its own compile and in its copy in ``update``'s module.  Written as one loop with branches, the
    update was scalar and cost a split step 3-4x the first-order update's time per cell (``docs/kernels.md``).
    While it was split into these loops they lost their vector code when a helper taking the rows was inlined
    into them (numba left the rows' reference counting in the loop), when the balance loop also stored the
    tracer into the new state, when the neighbours were read at indices chosen by a select (LLVM cannot bound
    them), and when the friction's loads sat under the run's switches (LLVM's cost model then kept the loop
    scalar)."""
    assert update_asm[name], f"muscl.{name} was never compiled by the update"
    _assert_vectorised_with_copy(update_asm[name], update_asm["update"], f"muscl.{name}", "update's")


def _assert_vectorised_with_copy(rec, caller_asm, name, caller) -> None:
    """The loop's own compile of each signature in ``rec`` and its copy in the caller's module assembly
    (``caller_asm``) both have packed double arithmetic or compares."""
    counts = [packed_arithmetic_or_compares(a) for a in own_code(rec)]
    assert all(n >= MIN_PACKED for n in counts), (
        f"{name} did not vectorise in its own compile: {counts} packed ymm/zmm double instructions")
    in_caller = function_bodies("".join(caller_asm))
    copies = [packed_arithmetic_or_compares(in_caller.get(symbol, "")) for _, symbol in rec]
    assert all(n >= MIN_PACKED for n in copies), (
        f"{name}'s copy in {caller} module is not vectorised: {copies} packed instructions")


# The vector passes of the second-order faces, holds and coefficients (`solver.muscl`): each cell's face states, the
# faces in select form, the holds that need no flux and those that do, and switching k.  Their callers (`x_fluxes`,
# `y_fluxes`, `x_holds`, `y_holds`, `cell_coefficients`) take minutes to compile, the scalar face pass above all, so
# the script compiles the loops alone, called with a stepper's own arrays (the types the callers pass), and checks
# their own compile: the code a process that compiles the kernels runs.  Their copies in the callers' modules are
# optimised again there; they were vectorised when checked by hand at 6598ad0 (docs/kernels.md).
FACE_LOOPS = ("_cell_states_row", "_vector_faces_row", "_rest_holds_row", "_vector_holds_row", "_k_row")

FACE_ASM_SCRIPT = textwrap.dedent('''
    import json, sys
    import numpy as np
    from solver import Material, Scene, Terrain, muscl
    from solver.plan import initial_state, make_setup
    from solver.state import DIST, LEN, PGX, PGY, PU, PV, PWX, PWY
    from solver.steppers import make_stepper

    t = Terrain.plane(slope_deg=35.0, nx=12, ny=6, dx=0.01)
    scene, mat = Scene(t, depth=np.full(t.shape, 0.02)), Material(phi_bed=25, phi_int=35)
    setup = make_setup(scene, mat, 2, split=True)
    state = initial_state(scene, mat, setup)
    p = make_stepper(setup, state)
    P, j = p.P, 3
    # x faces of row j (one row, offsets 1) with MUSCL-Hancock states, y faces between rows j-1 and j (offsets 0)
    muscl._cell_states_row(P[j], P[j], P[j], 1, 1, PU, PV, PWX, 1e-4, 1, 10)
    muscl._cell_states_row(P[j - 1], P[j], P[j + 1], 0, 0, PV, PU, PWY, 1e-4, 0, 12)
    muscl._vector_faces_row(P[j], P[j], 1, p.F[j], p.held_x[j], setup.fx[LEN, j], setup.fx[DIST, j], PU, PV, PGX,
                            setup.tanphi, setup.h_dry, True, 2, 9)
    muscl._vector_faces_row(P[j - 1], P[j], 0, p.G[j], p.held_y[j], setup.fy[LEN, j], setup.fy[DIST, j], PV, PU,
                            PGY, setup.tanphi, setup.h_dry, False, 0, 12)
    muscl._rest_holds_row(P[j], P[j], 1, p.held_x[j], setup.fx[DIST, j], PU, PV, PGX, setup.tanphi, 1, 11)
    muscl._vector_holds_row(P[j], P[j], 1, p.held_x[j], setup.fx[DIST, j], PU, PV, PGX, setup.tanphi, setup.h_dry, 1,
                            11)
    muscl._k_row(P[j], P[j - 1], P[j + 1], state.kap[j], p.kg[j], setup.h_dry, setup.k_act, setup.k_pass, 1.0,
                 setup.k_strain, 1e-4, 1, 10, 1, 1)
    module, out = muscl, {}
''') + _DUMP_NAMED


@pytest.fixture(scope="module")
def face_asm(tmp_path_factory):
    _skip_unless_vector_host()
    return _run(FACE_ASM_SCRIPT, *FACE_LOOPS, pythonpath=REPO, cache_dir=tmp_path_factory.mktemp("numba-cache"))


@pytest.mark.parametrize("name", FACE_LOOPS)
def test_second_order_face_loop_is_vectorised(face_asm, name):
    """Each vector pass of the second-order faces, holds and coefficients is packed double arithmetic or
    compares in its own compile.  Written inline in their callers, with helpers that took the packed rows and
    loads under selects (a wall's neighbour, a dry one's velocity), none of them was: numba left the rows'
    reference counting in the loops, and LLVM would not speculate the loads (``docs/kernels.md``)."""
    rec = face_asm[name]
    assert rec, f"muscl.{name} was never compiled"
    counts = [packed_arithmetic_or_compares(a) for a in own_code(rec)]
    assert all(n >= MIN_PACKED for n in counts), (
        f"muscl.{name} did not vectorise in its own compile: {counts} packed ymm/zmm double instructions")


# The loop of the snout flags over a chunk with a wet cell (`solver.pore_pressure`), which runs after every step of a
# debris flow with the paper's closure.  (The relaxation's loop is branches around a scalar `exp`, by choice.)
PORE_LOOPS = ("_snout_span",)

PORE_ASM_SCRIPT = textwrap.dedent('''
    import json, sys
    import numpy as np
    from solver import Terrain, pore_pressure

    t = Terrain.plane(slope_deg=35.0, nx=12, ny=6, dx=0.01)
    rng = np.random.default_rng(0)
    q = np.zeros((4, 6, 12))
    q[0] = rng.uniform(0.0, 0.02, (6, 12))
    q[1] = q[0] * rng.normal(size=(6, 12))
    flags = pore_pressure.snout_flags
    flags(q, np.zeros((6, 12), np.uint8), t.fx, t.fy, 1e-4, 1e-3, 0.0, 0, 6, 0, 12, np.zeros((6, 12), np.uint8))
    module, out = pore_pressure, {"callers": [flags.inspect_asm(s) for s in flags.signatures]}
''') + _DUMP_NAMED


@pytest.fixture(scope="module")
def pore_asm(tmp_path_factory):
    _skip_unless_vector_host()
    return _run(PORE_ASM_SCRIPT, *PORE_LOOPS, pythonpath=REPO, cache_dir=tmp_path_factory.mktemp("numba-cache"))


@pytest.mark.parametrize("name", PORE_LOOPS)
def test_pore_pressure_loop_is_vectorised(pore_asm, name):
    """The snout flags' loop is packed double arithmetic or compares in its own compile and in its copy in the
    caller's module.  Written with branches and signed indices (numba's negative-index test), it was scalar and
    took 14.5 ns a cell on the throughput study's grid wet throughout, against 3.5 (``docs/kernels.md``)."""
    assert pore_asm[name], f"pore_pressure.{name} was never compiled"
    _assert_vectorised_with_copy(pore_asm[name], pore_asm["callers"], f"pore_pressure.{name}", "its caller's")
