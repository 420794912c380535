"""The dilatancy model (George & Iverson 2014): its limits, exact relaxation, conservation and the direction of
its physics (loose contracts and liquefies, dense dilates and strengthens)."""

import math

import numpy as np
import pytest

from solver import Dilatancy, Material, Scene, Terrain, simulate
from solver.dilatancy import source
from solver.state import GZ, H, HU, INVA, NAUX

FLUID = dict(rho_f=1100.0, viscosity=0.01)


def material(phi_bed=40.7, **kw):
    m0 = kw.pop("m0", 0.61)
    rho = 2700.0 * m0 + 1100.0 * (1.0 - m0)
    return Material(phi_bed=phi_bed, phi_int=phi_bed, rho=rho, fluid_fraction=1.0 - m0, earth_pressure="isotropic",
                    **FLUID, **kw)


def mixture_mass(r, terrain, rho_s=2700.0, rho_f=1100.0):
    """∫ ρ h dA with ρ = ρ_s m + ρ_f (1 - m), from the run's depth and solid fraction (kg)."""
    h = r.depth
    return float(np.sum((rho_f * h + (rho_s - rho_f) * r.solid_fraction * h) * terrain.cell_area))


def slope_scene(nx=160, dx=0.05, slope=32.0, ny=1, boundary="wall"):
    t = Terrain.plane(slope, nx=nx, ny=ny, dx=dx)
    h0 = np.where((t.x > 0.5) & (t.x < 1.5), 0.1, 0.0) * np.ones((ny, 1))
    return Scene(t, h0, boundary=boundary)


def test_no_dilatancy_and_no_drainage_is_the_constant_lambda_model():
    # c1 = 0 switches dilatancy off and k = 0 drainage: p_b / (rho g h) is then a tracer that starts uniform, and
    # the flow must be the plain model's with that constant lambda (D-Claw's kappa = 1 momentum equations)
    scene = slope_scene()
    model = Dilatancy(c1=0.0, permeability=0.0)
    r = simulate(scene, material(), 2.0, pore_pressure=model, stop_at_rest=False)
    plain = model.kernel_material(material())
    ref = simulate(scene, plain, 2.0, stop_at_rest=False)
    assert r.steps == ref.steps and r.volume_dilated == 0.0
    assert np.max(np.abs(ref.u)) > 0.5                                  # it flows
    np.testing.assert_allclose(r.depth, ref.depth, rtol=0.0, atol=1e-13)
    np.testing.assert_allclose(r.u, ref.u, rtol=1e-10, atol=1e-12)      # round-off in the thinnest front cell
    wet = r.depth > 1e-6
    np.testing.assert_allclose(r.lam[wet], plain.lambda0, rtol=1e-12)
    np.testing.assert_allclose(r.solid_fraction[wet], model.m0, rtol=1e-12)


def _one_cell_source(h, lam0, dt, model, mat, speed=0.0, steps=1, m0=None):
    """``steps`` source steps of one cell (its speed held): (p_b, h, m, added volume) after the last, and λ after
    each."""
    q = np.zeros((4, 1, 1))
    q[H] = h
    q[HU] = speed * h
    aux = np.zeros((NAUX, 1, 1))
    aux[GZ] = 9.81
    aux[INVA] = 1.0
    m0 = model.m0 if m0 is None else m0
    hm = np.full((1, 1), m0 * h)
    hl = np.full((1, 1), lam0 * h)
    m = np.full((1, 1), m0)
    lam = np.full((1, 1), lam0)
    lam_k = lam.copy()
    dvol = np.zeros(1)
    phi = math.radians(mat.phi_bed)
    history = []
    for _ in range(steps):
        source(q, hm, hl, m, lam, lam_k, aux, np.zeros((1, 1), np.uint8), 1e-9, dt, model.m0, model.c1,
               model.m_crit, model.permeability, model.m_perm, model.perm_scale, model.compressibility,
               model.sigma_0, model.grain_length, model.rho_s, model.shear_scale, mat.rho_f, mat.viscosity,
               math.tan(phi), 0, 1, 0, 1, dvol)
        history.append(lam[0, 0])
    rho = model.rho_s * m[0, 0] + mat.rho_f * (1.0 - m[0, 0])
    return lam[0, 0] * rho * 9.81 * q[H, 0, 0], q[H, 0, 0], m[0, 0], dvol[0], np.array(history)


@pytest.mark.parametrize("rdt", [1e-3, 0.5, 20.0])
def test_excess_pore_pressure_at_rest_relaxes_exactly_towards_hydrostatic(rdt):
    # at rest dp/dt = -r (p - p_h), r = 2 k zeta / (h mu), zeta = 3 / (2 alpha h) + g rho_f (rho - rho_f) / (4 rho),
    # 1 / alpha = m (sigma_e + sigma_0) / a: one step of any length is the exponential, never an overshoot
    model, mat = Dilatancy(), material()
    h, lam0, g = 0.2, 0.9, 9.81
    rho = 2700.0 * 0.61 + 1100.0 * 0.39
    p0, p_h = lam0 * rho * g * h, 1100.0 * g * h
    inv_alpha = 0.61 * (rho * g * h - p0 + model.sigma_0) / model.compressibility
    zeta = 1.5 * inv_alpha / h + g * 1100.0 * (rho - 1100.0) / (4.0 * rho)
    k = model.permeability * math.exp(-(0.61 - model.m_perm) / model.perm_scale)
    r = 2.0 * k * zeta / (h * mat.viscosity)
    p, h_new, m_new, added, _ = _one_cell_source(h, lam0, rdt / r, model, mat)
    np.testing.assert_allclose(p, p_h + (p0 - p_h) * math.exp(-rdt), rtol=1e-12)
    # draining excess pressure consolidates: denser, thinner, the same mass
    assert m_new > 0.61 and h_new < h and added < 0.0
    np.testing.assert_allclose(h_new * (2700.0 * m_new + 1100.0 * (1.0 - m_new)), rho * h, rtol=1e-14)


def test_without_permeability_pore_pressure_at_rest_stays():
    p, h_new, m_new, added, _ = _one_cell_source(0.2, 0.9, 10.0, Dilatancy(permeability=0.0), material())
    rho = 2700.0 * 0.61 + 1100.0 * 0.39
    np.testing.assert_allclose(p, 0.9 * rho * 9.81 * 0.2, rtol=1e-14)
    assert h_new == 0.2 and m_new == 0.61 and added == 0.0


def test_a_fast_layer_near_the_critical_state_settles_without_flipping():
    # 4 cm at 4.8 m/s, m = 0.604: m_eq is 0.612 when the grains carry the whole weight and 0.591 when they carry
    # none, so p_b has a balance in between; the dilatancy forcing alone moves p_b by more than rho g h in one
    # 12 ms step, and a step with its coefficients frozen flips p_b between 0 and lithostatic every step
    _, _, _, _, lam = _one_cell_source(0.043, 0.0, 0.0118, Dilatancy(), material(), speed=4.8, steps=40, m0=0.604)
    steps = np.diff(lam)
    assert np.sum(steps[1:] * steps[:-1] < 0.0) <= 2          # it approaches its balance (which m moves)
    assert np.max(np.abs(steps[3:])) < 0.05 and 0.05 < lam[-1] < 0.95


def test_a_resting_layer_drains_to_hydrostatic_and_no_further():
    t = Terrain.plane(0.0, nx=6, ny=3, dx=0.1)
    model = Dilatancy(lambda_initial=0.95)
    r = simulate(Scene(t, np.full(t.shape, 0.1)), material(), 30.0, pore_pressure=model, stop_at_rest=False)
    lam_h = 1100.0 / (2700.0 * r.solid_fraction + 1100.0 * (1.0 - r.solid_fraction))
    np.testing.assert_allclose(r.lam, lam_h, rtol=1e-9)
    assert np.all(r.u == 0.0) and np.all(r.solid_fraction > 0.61)
    np.testing.assert_allclose(mixture_mass(r, t), (2700.0 * 0.61 + 1100.0 * 0.39) * 0.1 * 18 * 0.01, rtol=1e-13)


@pytest.mark.parametrize("order, split", [(1, False), (2, False), (2, True)])
def test_mixture_mass_is_conserved_and_the_volume_balance_closes(order, split):
    # a closed 2-D box on a slope: the flow piles against the lower wall; solid and fluid mass together are
    # conserved to round-off, and the volume changes by exactly what dilation added
    t = Terrain.plane(35.0, nx=60, ny=12, dx=0.05)
    h0 = np.where((np.abs(t.x - 2.0) < 0.4)[None, :] & (np.abs(t.y) < 0.2)[:, None], 0.1, 0.0)
    scene = Scene(t, h0)
    model = Dilatancy()
    mass0 = float(np.sum(h0 * t.cell_area)) * (2700.0 * 0.61 + 1100.0 * 0.39)
    r = simulate(scene, material(), 3.0, order=order, split=split, pore_pressure=model, stop_at_rest=False)
    assert np.max(r.max_speed) > 1.0 and r.volume_dilated != 0.0
    np.testing.assert_allclose(mixture_mass(r, t), mass0, rtol=1e-12)
    assert r.mass_error < 1e-12
    assert np.all((r.solid_fraction >= 0.0) & (r.solid_fraction <= 1.0))
    assert np.all((r.lam >= 0.0) & (r.lam <= 1.0))


def test_solid_volume_is_transported_conservatively_without_drainage():
    t = Terrain.plane(35.0, nx=60, ny=12, dx=0.05)
    h0 = np.where((np.abs(t.x - 2.0) < 0.4)[None, :] & (np.abs(t.y) < 0.2)[:, None], 0.1, 0.0)
    r = simulate(Scene(t, h0), material(), 2.0, pore_pressure=Dilatancy(permeability=0.0), stop_at_rest=False)
    assert r.volume_dilated == 0.0
    np.testing.assert_allclose(np.sum(r.solid_fraction * r.depth * t.cell_area),
                               0.61 * np.sum(h0 * t.cell_area), rtol=1e-12)


@pytest.mark.parametrize("m0, sign", [(0.56, +1), (0.70, -1)])
def test_loose_contracts_and_liquefies_dense_dilates_and_drains(m0, sign):
    # Iverson & George (2014): shearing a mixture looser than its equilibrium m contracts it and raises the pore
    # pressure above hydrostatic; a denser one dilates and lowers it (and strengthens: tan(phi + psi))
    scene = slope_scene(slope=38.0)
    model = Dilatancy(m0=m0, lambda_initial=None)
    mat = material(phi_bed=30.0, m0=m0)
    r = simulate(scene, mat, 0.6, pore_pressure=model, stop_at_rest=False)
    wet = r.depth > 0.02
    lam_h = 1100.0 / (2700.0 * m0 + 1100.0 * (1.0 - m0))
    assert wet.sum() > 10
    assert sign * (np.median(r.lam[wet]) - lam_h) > 0.02
    assert sign * (np.median(r.solid_fraction[wet]) - m0) > 0.0


def test_bad_parameters_and_materials_are_refused_by_name():
    with pytest.raises(ValueError, match="m0"):
        Dilatancy(m0=1.2)
    with pytest.raises(ValueError, match="permeability"):
        Dilatancy(permeability=-1e-9)
    with pytest.raises(ValueError, match="viscosity"):
        simulate(slope_scene(), Material(phi_bed=30.0, phi_int=30.0, rho=2000.0, rho_f=1100.0), 1.0,
                 pore_pressure=Dilatancy())
    with pytest.raises(ValueError, match="rho_f"):
        simulate(slope_scene(), Material(phi_bed=30.0, phi_int=30.0, viscosity=0.01), 1.0, pore_pressure=Dilatancy())
