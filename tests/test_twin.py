"""The numba steps equal their slow NumPy twins (solver.reference) on random valid states.

Two independent implementations of each scheme: the first-order row sweep keeps rings of rows in flat scratch
blocks over strips of columns, the second-order passes store every flux; the twin is whole-array NumPy written
from physics.md.  They must agree to rounding on every cell, for every kind of face (walls, open edges, faces
held at rest, dry fronts), with pore-pressure transport, with k relaxing by strain, across strip boundaries and
across the row blocks of several threads; the step's statistics must describe the state it wrote.
"""

import dataclasses

import numba
import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from solver import Material, Scene, Terrain
from solver import reference as ref
from solver.box import active_box, box_after_step
from solver.plan import initial_state, make_setup
from solver.row_sweep import CHUNK, TW
from solver.state import H, HL, HU, HV, ST_CHANGED, ST_HMIN, ST_IHI, ST_ILO, ST_KE, ST_MOVING
from solver.steppers import FirstOrder, SecondOrder


def _random_case(seed, ny, nx, mode):
    rng = np.random.default_rng(seed)
    z = rng.normal(size=(ny, nx)) * 0.03 + np.linspace(0.0, -0.4, nx)[None, :] + np.linspace(0, 0.1, ny)[:, None]
    t = Terrain.from_dem(z, dx=0.1)
    h = rng.uniform(0.0, 0.1, size=(ny, nx))
    h[rng.uniform(size=h.shape) < 0.3] = 0.0
    walls = rng.uniform(size=(ny, nx)) < 0.1
    h[walls] = 0.0
    u, v = rng.normal(size=(ny, nx)), rng.normal(size=(ny, nx))
    at_rest = rng.uniform(size=(ny, nx)) < 0.5
    u[at_rest] = 0.0
    v[at_rest] = 0.0
    edges = {e: ("open" if rng.uniform() < 0.5 else "wall") for e in ("x_lo", "x_hi", "y_lo", "y_hi")}
    sc = Scene(t, h, walls=walls, boundary=edges, velocity=(u, v))
    mat = Material(phi_bed=rng.uniform(5, 30), phi_int=35.0, lambda0=rng.uniform(0, 0.9), viscosity=0.1,
                   fluid_fraction=0.4, rho=2000.0, rho_f=1000.0, earth_pressure=mode)
    if mode in ("switching", "isotropic") and rng.uniform() < 0.5:
        # a Voellmy material: isotropic stress, no transverse shear, and a turbulent drag stiff in the films
        mat = dataclasses.replace(mat, rheology="voellmy", xi=rng.uniform(10.0, 2000.0))
    return sc, mat


def _prepare(sc, mat, order, tracer, kap_prev=None, dt_prev=0.0):
    setup = make_setup(sc, mat, order, tracer=tracer)
    state = initial_state(sc, mat, setup)
    if tracer:
        state.lam[:] = np.random.default_rng(1).uniform(0.0, 0.9, size=state.lam.shape)
        state.q[HL] = state.q[H] * state.lam
    if kap_prev is not None:
        state.kap[:] = kap_prev
    state.dt_prev = dt_prev
    return setup, state


def _twin_args(setup, state):
    s = setup
    return dict(aux=s.aux, fx=s.fx, fy=s.fy, wall=s.wall.astype(bool), lam=state.lam, material_k=(s.k_act, s.k_pass),
                mode=s.mode, tanphi=s.tanphi, sin_phi_int=s.sin_phi_int, visc=s.visc, turb=s.turb, h_dry=s.h_dry,
                open_x=s.open_x, open_y=s.open_y, curvature=s.curvature, transverse=s.transverse, tracer=s.tracer,
                kap_prev=state.kap.copy(), strain_k=s.k_strain, dt_prev=state.dt_prev, h_tol=s.h_tol)


def _assert_state(qn, q_ref, fields):
    scale = max(1e-12, np.abs(q_ref[:fields]).max())
    np.testing.assert_allclose(qn[:fields], q_ref[:fields], rtol=0, atol=1e-12 * scale)


def _assert_stats(stats, q0, q_ref, area, wall):
    """The row statistics describe the twin's new state: least depth's sign, motion, change, extent, energy."""
    h, mx, my = q_ref[H], q_ref[HU], q_ref[HV]
    np.testing.assert_array_equal(stats[:, ST_HMIN] >= 0.0, h.min(axis=1) >= 0.0)
    moving = ((mx != 0.0) | (my != 0.0)) & ~wall
    np.testing.assert_array_equal(stats[:, ST_MOVING] != 0.0, moving.any(axis=1))
    changed = np.abs(h - q0[H]) > 1e-12 * max(1e-12, np.abs(q0[H]).max())
    assert np.all(stats[changed.any(axis=1), ST_CHANGED] != 0.0)
    rows = (h > 0.0).any(axis=1)
    np.testing.assert_array_equal(stats[:, ST_IHI] >= 0, rows)
    cols = np.arange(h.shape[1])
    np.testing.assert_array_equal(stats[rows, ST_ILO], [cols[r > 0.0].min() for r in h[rows]])
    np.testing.assert_array_equal(stats[rows, ST_IHI], [cols[r > 0.0].max() for r in h[rows]])
    with np.errstate(invalid="ignore", divide="ignore"):
        ke = np.where(moving, 0.5 * (mx ** 2 + my ** 2) / np.where(moving, h, 1.0), 0.0) * area
    np.testing.assert_allclose(stats[:, ST_KE], ke.sum(axis=1), rtol=1e-10, atol=1e-14 * max(ke.max(), 1e-300))


def _second_order_with_coefficients(seed, ny, nx, mode):
    """A random case's second-order stepper over the whole grid, its coefficients computed from the state:
    ``(setup, state, stepper, box)``."""
    sc, mat = _random_case(seed, ny, nx, mode)
    setup, state = _prepare(sc, mat, 2, False)
    stepper = SecondOrder(setup, state)
    box = (0, ny, 0, nx)
    stepper.coefficients(state.q, box)
    return setup, state, stepper, box


def _first_order_both(sc, mat, tracer=False, kap_prev=None, dt_prev=0.0, threads=1):
    setup, state = _prepare(sc, mat, 1, tracer, kap_prev, dt_prev)
    q0 = state.q.copy()
    q_ref, dt, rate_ref, kap_ref = ref.step(q0, cfl=0.8, details=True, **_twin_args(setup, state))
    stepper = FirstOrder(setup, state)
    box = (0, *setup.shape[:1], 0, setup.shape[1])
    old = numba.get_num_threads()
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    try:
        _, _, rate = stepper.advance(box, dt if rate_ref > 0.0 else 0.0)
    finally:
        numba.set_num_threads(old)
    return setup, stepper, q0, q_ref, rate_ref, rate, kap_ref


def _check_first_order(sc, mat, **kw):
    setup, stepper, q0, q_ref, rate_ref, rate, kap_ref = _first_order_both(sc, mat, **kw)
    if rate_ref == 0.0:         # nothing to do on an all-dry grid (hypothesis draws some)
        return setup, stepper, kap_ref
    assert rate == pytest.approx(rate_ref, rel=1e-12)
    _assert_state(stepper.qn, q_ref, setup.fields)
    _assert_stats(stepper.stats, q0, q_ref, sc.terrain.cell_area, sc.walls)
    return setup, stepper, kap_ref


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31), st.integers(1, 9), st.integers(2, 11),
       st.sampled_from(["switching", "active", "passive", "isotropic"]), st.booleans())
def test_first_order_step_equals_numpy_twin(seed, ny, nx, mode, tracer):
    sc, mat = _random_case(seed, ny, nx, mode)
    _check_first_order(sc, mat, tracer=tracer)


@pytest.mark.parametrize("threads", [1, 2])
def test_first_order_across_strips_and_threads(threads):
    """A grid three strips wide and 13 rows deep, split into row blocks when two threads run."""
    sc, mat = _random_case(7, 13, 2 * TW + 37, "switching")
    _check_first_order(sc, mat, tracer=True, threads=threads)



def _patchy_case():
    """Patches of mass far apart on a grid 40 rows deep and three strips wide: three blocks, one against the open
    east edge, and a diagonal streak across the boundary of the first two strips, so that the rows of the row
    sweep step different columns, and neighbouring rows different ones (``solver.row_sweep._row_ranges``)."""
    ny, nx = 40, 2 * TW + 37
    sc0, mat = _random_case(5, ny, nx, "switching")
    rng = np.random.default_rng(9)
    keep = np.zeros((ny, nx), bool)
    keep[2:7, 10:41] = True
    keep[20:34, 300:331] = True
    keep[34:40, nx - 12:] = True
    for j in range(8, 20):                          # one to three columns further east a row
        keep[j, 236 + 2 * (j - 8) + (j % 2):244 + 2 * (j - 8) + (j % 2)] = True
    h = np.where(keep & ~sc0.walls, rng.uniform(0.01, 0.1, size=(ny, nx)), 0.0)
    u, v = rng.normal(size=(ny, nx)), rng.normal(size=(ny, nx))
    sc = Scene(sc0.terrain, h, walls=sc0.walls & ~keep, boundary={"x_lo": "wall", "x_hi": "open", "y_lo": "open",
                                                                    "y_hi": "wall"}, velocity=(u, v))
    return sc, mat


@pytest.mark.parametrize("threads", [1, 2])
def test_first_order_stepping_only_near_the_mass(threads):
    """The row sweep steps each row over the columns near its mass and copies the rest: on patches of mass far
    apart it steps under a fifth of the box, neighbouring rows step different columns, and the step is still the
    twin's, statistics included."""
    from solver.row_sweep import U0, _row_ranges

    sc, mat = _patchy_case()
    ny, nx = sc.depth.shape
    rng = _row_ranges(sc.depth[None], 0, ny, 0, nx, True)[2:ny + 2]
    width = rng[:, U0 + 1] - rng[:, U0]
    assert width.sum() < 0.2 * sc.depth.size
    assert np.count_nonzero(np.diff(rng[:, U0]) != 0) > 10
    _check_first_order(sc, mat, tracer=True, threads=threads)


def _wet_kap(sc):
    """The k of a previous step: any k in wet cells, a dry cell's (1, the switching mode's) elsewhere, which every
    step gives a cell it steps while dry.  The sweep leaves k as it is where it does not step, so a k that no step
    could have left in a dry cell would stay there (the whole-box sweep would make it 1)."""
    kap = np.random.default_rng(5).uniform(0.8, 4.0, sc.depth.shape)
    return np.where(sc.depth > 0.0, kap, 1.0)


def _near_and_whole_steppers():
    """The patchy case with k relaxing by strain, twice: a first-order stepper that steps only near the mass, and one
    that keeps the mass fluxes and so steps every column of the box; each as (setup, state, stepper)."""
    sc, mat0 = _patchy_case()
    mat = dataclasses.replace(mat0, k_strain=0.05, rheology="mixture")
    out = []
    for whole in (False, True):
        setup, state = _prepare(sc, mat, 1, True, _wet_kap(sc), 2e-3)
        out.append((setup, state, FirstOrder(setup, state, keep_mass_flux=whole)))
    return out


def test_stepping_only_near_the_mass_changes_no_bit():
    """The same step over the whole box (a stepper that keeps the mass fluxes steps every column) gives the same
    state, k, rates and statistics bit for bit."""
    out = []
    for setup, state, stepper in _near_and_whole_steppers():
        box = (0, setup.shape[0], 0, setup.shape[1])
        rate = stepper.rate(box)
        res = stepper.advance(box, 0.8 / rate)
        out.append((stepper.qn.copy(), stepper.kap_next.copy(), stepper.stats.copy(), stepper.rate_y.copy(), res))
    (qa, ka, sa, ya, ra), (qb, kb, sb, yb, rb) = out
    assert ra == rb
    for a, b in ((qa, qb), (ka, kb), (sa, sb), (ya, yb)):
        np.testing.assert_array_equal(a, b)


def test_stepping_only_near_the_mass_changes_no_bit_over_many_steps():
    """Runs of 40 steps, the box following the mass: the sweep writes the new state and k only where it stepped and
    the stepper copies only those columns into the state, so everywhere else the state stays as the last step that
    stepped it left it; the whole-box sweep gives the same states and k bit for bit, step by step."""
    runs = []
    for setup, state, stepper in _near_and_whole_steppers():
        box = active_box(state.q[0], 2)
        states = []
        for _ in range(40):
            stepper.step(box, 1e9)
            states.append((state.q.copy(), state.kap.copy()))
            box = box_after_step(stepper.stats, box, setup.shape, 2)
        runs.append(states)
    for (qa, ka), (qb, kb) in zip(*runs):
        np.testing.assert_array_equal(qa, qb)
        np.testing.assert_array_equal(ka, kb)

def test_first_order_on_a_moving_grid_with_a_few_resting_cells():
    """The row sweep decides the static hold only in chunks of faces that touch a fluid cell at rest
    (``solver.row_sweep._faces``); the random cases above are half at rest and a third dry, so only their
    narrowest grids have chunks that skip it.  Here most rows move throughout, so most chunks of a wide grid
    skip the hold, and four resting cells (two of them side by side) send theirs through it: both kinds of
    chunk must give the twin's step (with ``_moving_faces`` storing no tangential flux, this test fails)."""
    ny, nx = 7, 3 * CHUNK + 11
    rng = np.random.default_rng(11)
    z = rng.normal(size=(ny, nx)) * 0.01 + np.linspace(0.0, -0.5, nx)[None, :]
    h = rng.uniform(0.02, 0.1, size=(ny, nx))
    u, v = rng.uniform(0.2, 1.0, size=(ny, nx)), rng.normal(size=(ny, nx)) * 0.3
    for j, i in ((1, 5), (3, CHUNK + 3), (3, CHUNK + 4), (5, 2 * CHUNK + 20)):
        u[j, i] = v[j, i] = 0.0
    sc = Scene(Terrain.from_dem(z, dx=0.1), h, velocity=(u, v))
    mat = Material(phi_bed=20.0, phi_int=35.0, earth_pressure="switching")
    moving_rows = [j for j in range(ny) if np.all((u[j] != 0.0) | (v[j] != 0.0))]
    assert len(moving_rows) >= 3                        # rows whose every chunk skips the hold
    _check_first_order(sc, mat)


def test_first_order_k_strain():
    """k relaxing with strain reads the previous step's k and the previous dt, as the twin does."""
    sc, mat0 = _random_case(3, 6, 40, "switching")
    mat = dataclasses.replace(mat0, k_strain=0.05, rheology="mixture")
    kap_prev = np.random.default_rng(5).uniform(0.8, 4.0, size=sc.depth.shape)
    setup, stepper, kap_ref = _check_first_order(sc, mat, kap_prev=kap_prev, dt_prev=2e-3)
    moving = (stepper.qn[HU] != 0.0) | (stepper.qn[HV] != 0.0)
    np.testing.assert_allclose(stepper.kap_next[moving], kap_ref[moving], rtol=1e-12)
    k = stepper.kap_next
    assert np.any((k != 1.0) & (k != setup.k_act) & (k != setup.k_pass))   # relaxation did something


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31), st.integers(1, 8), st.integers(3, 11),
       st.sampled_from(["switching", "active", "passive", "isotropic"]), st.booleans(), st.booleans())
# found by CI on 2026-12-24: a cell leaving rest with hu ~ 1e-19 in its first stage, whose sign decided whether
# transverse shear resisted it (solver.sources.transverse_shear now reads a velocity inside the dead band as rest)
@example(seed=1_109_922_504, ny=8, nx=4, mode="passive", tracer=False, strain=False)
def test_second_order_step_equals_numpy_twin(seed, ny, nx, mode, tracer, strain):
    sc, mat = _random_case(seed, ny, nx, mode)
    kap_prev = None
    if strain:
        mat = dataclasses.replace(mat, k_strain=0.05)
        kap_prev = np.random.default_rng(seed % 7).uniform(0.8, 4.0, size=sc.depth.shape)
    setup, state = _prepare(sc, mat, 2, tracer, kap_prev, 2e-3 if strain else 0.0)
    q0 = state.q.copy()
    q_ref, dt, rate_ref = ref.step_muscl(q0, cfl=0.8, **_twin_args(setup, state))
    assume(rate_ref > 0.0)
    stepper = SecondOrder(setup, state)
    box = (0, setup.shape[0], 0, setup.shape[1])
    rate = sum(stepper.fluxes(state.q, box))       # (rate_x, rate_y): the unsplit step sums them
    assert rate == pytest.approx(rate_ref, rel=1e-12)
    _, ok, _ = stepper.advance(box, dt, fluxes_known=True)
    assume(ok)      # a step the stepper would retry at half dt
    _assert_state(stepper.qn, q_ref, setup.fields)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31), st.integers(1, 8), st.integers(2, 11),
       st.sampled_from(["switching", "active", "passive", "isotropic"]))
def test_the_split_steps_holds_pass_decides_as_face_hold_face_by_face(seed, ny, nx, mode):
    """The holds that a split step's second sweep keeps are decided by a vector pass over the faces between two
    grid cells, the edges by the scalar path: on every face of a random state (walls, open edges, dry, resting
    and moving cells) the hold is the one the scalar ``solver.faces.face_hold`` decides, whatever the array held
    before.  The vector pass takes the mass flux of a face with one side at rest from ``hllc_select``, which is
    ``hllc``'s up to rounding: a face whose ``hllc`` mass flux is within rounding of zero may go either way, and
    is left out (a few per cent of the faces)."""
    from solver.muscl import _face_hold
    from solver.riemann import hllc
    from solver.state import DIST, GX, GY, H

    setup, state, stepper, box = _second_order_with_coefficients(seed, ny, nx, mode)
    q = state.q
    stepper.held_x[:] = 7           # no hold has this value: every face must be written
    stepper.held_y[:] = 7
    stepper._holds(q, box, True)
    stepper._holds(q, box, False)
    s, w = setup, setup.wall
    args = (q, stepper.vel, stepper.kg, state.lam, s.aux, s.tanphi, s.h_dry)
    vel, kg, lam = stepper.vel, stepper.kg, state.lam

    def rounds_to_zero(n, a, b):
        """Whether the hllc mass flux between cells a and b (normal velocity component n) is within rounding
        of zero, with a side at rest."""
        un, ut = vel[n], vel[1 - n]
        if (un[a] == 0.0 and ut[a] == 0.0) == (un[b] == 0.0 and ut[b] == 0.0):
            return False
        fh = hllc(q[H][a], un[a], ut[a], lam[a], kg[a], q[H][b], un[b], ut[b], lam[b], kg[b], s.h_dry)[0]
        scale = max(q[H][a], q[H][b]) * (abs(un[a]) + abs(un[b]) + np.sqrt(max(kg[a], kg[b]) * max(q[H][a], q[H][b])))
        return abs(fh) <= 1e-12 * scale

    skipped = 0
    for j in range(ny):
        for f in range(nx + 1):
            inL, inR = f >= 1 and w[j, f - 1] == 0, f < nx and w[j, f] == 0
            if inL and inR and rounds_to_zero(0, (j, f - 1), (j, f)):
                skipped += 1
                continue
            assert stepper.held_x[j, f] == _face_hold(*args, 0, GX, inL, j, f - 1, inR, j, f, s.fx[DIST, j, f])
    for f in range(ny + 1):
        for i in range(nx):
            inL, inR = f >= 1 and w[f - 1, i] == 0, f < ny and w[f, i] == 0
            if inL and inR and rounds_to_zero(1, (f - 1, i), (f, i)):
                skipped += 1
                continue
            assert stepper.held_y[f, i] == _face_hold(*args, 1, GY, inL, f - 1, i, inR, f, i, s.fy[DIST, f, i])
    # counted as here over 1500 random cases of this generator: 1.5 % of the faces on average, 8.5 % at the 99th
    # percentile, 17 % at most (2 of the 12 faces of a 2 x 2 grid); 7 cases left out more than a tenth, all small
    assert skipped <= 0.25 * (ny * (nx + 1) + (ny + 1) * nx)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**31), st.integers(1, 8), st.integers(3, 11),
       st.sampled_from(["switching", "active", "passive", "isotropic"]), st.booleans(), st.booleans())
def test_vector_face_pass_equals_face_flux_face_by_face(seed, ny, nx, mode, decide, hancock):
    """The second-order passes over faces run a vector pass in select form over the faces with two grid cells on
    either side and leave walls, edges and held faces to the scalar ``face_flux``: on every face of a random
    state (walls, open edges, dry and resting cells, holds decided or reused, MUSCL or Hancock states) the
    result is the scalar path's, to rounding."""
    from solver.muscl import _face
    from solver.state import DIST, FC, FH, FL, FN, FT, GX, GY, LEN, PWX, PWY

    setup, state, stepper, box = _second_order_with_coefficients(seed, ny, nx, mode)
    q = state.q
    rng = np.random.default_rng(seed)
    if not decide:
        stepper.held_x[:] = rng.integers(0, 4, size=stepper.held_x.shape)
        stepper.held_y[:] = rng.integers(0, 4, size=stepper.held_y.shape)
    was_x, was_y = stepper.held_x.copy(), stepper.held_y.copy()
    half_dt = 2e-3 if hancock else 0.0
    rx, ry = stepper.fluxes(q, box, reuse_held=not decide, half_dt=half_dt, coefficients=False)
    s, w = setup, setup.wall
    args = (q, stepper.vel, stepper.kg, state.lam, s.aux, s.tanphi, s.h_dry)
    comps = [FH, FN, FT, FL, FC]
    scale = max(float(np.abs(stepper.F[:, comps]).max()), float(np.abs(stepper.G[:, comps]).max()), 1e-300)
    best_x = np.zeros(ny)
    for j in range(ny):
        for f in range(nx + 1):
            inL, inR = f >= 1 and w[j, f - 1] == 0, f < nx and w[j, f] == 0
            if not (inL or inR):
                continue
            fh, fn, ft, fl, fc, sw, hold = _face(
                *args, 0, GX, inL, j, f - 1, inR, j, f, f >= 2 and w[j, f - 2] == 0, j, f - 2,
                f + 1 < nx and w[j, f + 1] == 0, j, f + 1, s.fx[LEN, j, f], s.fx[DIST, j, f],
                f == 0 and s.open_x[0], f == nx and s.open_x[1], not decide, int(was_x[j, f]), half_dt, stepper.P,
                PWX)
            np.testing.assert_allclose(stepper.F[j, comps, f], [fh, fn, ft, fl, fc], rtol=0, atol=1e-12 * scale)
            assert stepper.held_x[j, f] == hold
            best_x[j] = max(best_x[j], sw)
    assert rx == pytest.approx(best_x.max(), rel=1e-12)
    if ny < 2:
        return
    best_y = np.zeros(ny + 1)
    for f in range(ny + 1):
        for i in range(nx):
            inL, inR = f >= 1 and w[f - 1, i] == 0, f < ny and w[f, i] == 0
            if not (inL or inR):
                continue
            fh, fn, ft, fl, fc, sw, hold = _face(
                *args, 1, GY, inL, f - 1, i, inR, f, i, f >= 2 and w[f - 2, i] == 0, f - 2, i,
                f + 1 < ny and w[f + 1, i] == 0, f + 1, i, s.fy[LEN, f, i], s.fy[DIST, f, i],
                f == 0 and s.open_y[0], f == ny and s.open_y[1], not decide, int(was_y[f, i]), half_dt, stepper.P,
                PWY)
            np.testing.assert_allclose(stepper.G[f, comps, i], [fh, fn, ft, fl, fc], rtol=0, atol=1e-12 * scale)
            assert stepper.held_y[f, i] == hold
            best_y[f] = max(best_y[f], sw)
    assert ry == pytest.approx(best_y.max(), rel=1e-12)
