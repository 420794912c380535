"""The bed's curvature tensor on a DEM: the centripetal load a flow feels is the normal curvature of the bed along
its direction, whatever that direction is on the grid.

Truth: for a surface z(x, y) the normal curvature along a tangent vector is II(e, e) with the second fundamental
form ``II = (z_xx dx^2 + 2 z_xy dx dy + z_yy dy^2) / sqrt(1 + p^2 + q^2)`` over the map increments of the unit
tangent (differential geometry of a graph surface); the cell's frame has e_x along map x and e_y the bed-parallel
normal to it (``solver.terrain``).
"""

import dataclasses
import math

import numpy as np
import pytest

from solver import Material, Scene, Terrain, simulate
from solver.state import CXX, CXY, CYY

N, DX = 41, 1.0


def _quadric(A, B, C, p, q):
    x = (np.arange(N) + 0.5 - N / 2) * DX
    X, Y = np.meshgrid(x, x)
    return A * X ** 2 + B * X * Y + C * Y ** 2 + p * X + q * Y


def _exact(A, B, C, p, q, u, v):
    """II(V, V) for the bed-frame velocity (u, v) at the origin of the quadric."""
    E, F, G = 1 + p * p, p * q, 1 + q * q
    n = math.sqrt(1 + p * p + q * q)
    ex = np.array([1 / math.sqrt(E), 0.0])                     # map increments of e_x
    ey = np.array([-F / (math.sqrt(E) * n), math.sqrt(E) / n])   # of e_y: unit, tangent, normal to e_x
    d = u * ex + v * ey
    return (2 * A * d[0] ** 2 + 2 * B * d[0] * d[1] + 2 * C * d[1] ** 2) / n


def _tensor_load(t, u, v):
    j = i = N // 2
    return t.aux[CXX, j, i] * u * u + 2 * t.aux[CXY, j, i] * u * v + t.aux[CYY, j, i] * v * v


@pytest.mark.parametrize("seed", range(6))
def test_normal_curvature_along_any_direction_is_the_second_fundamental_form(seed):
    rng = np.random.default_rng(seed)
    A, B, C = rng.uniform(-0.01, 0.01, 3)
    p, q = rng.uniform(-0.8, 0.8, 2)
    t = Terrain.from_dem(_quadric(A, B, C, p, q), dx=DX)
    scale = abs(A) + abs(B) + abs(C)
    for ang in np.linspace(0.0, np.pi, 7):
        u, v = math.cos(ang), math.sin(ang)
        assert _tensor_load(t, u, v) == pytest.approx(_exact(A, B, C, p, q, u, v), abs=0.03 * scale)


def test_a_diagonal_gully_does_not_press_a_flow_along_its_floor():
    """A straight gully running at 45 degrees to the grid is curved only across: a flow along its floor feels no
    centripetal load, one across it the gully's curvature.  (Without the twist term both feel the latter.)"""
    x = (np.arange(N) + 0.5) * DX
    X, Y = np.meshgrid(x, x)
    along, across = (X + Y) / math.sqrt(2), (X - Y) / math.sqrt(2)
    a, slope = 0.02, 0.3
    t = Terrain.from_dem(a * across ** 2 - slope * along, dx=DX)
    j = i = N // 2
    # the bed-frame direction of the floor: its map direction (1, 1), then into the frame's (e_x, e_y)
    p, q = -slope / math.sqrt(2), -slope / math.sqrt(2)
    E, F, n = 1 + p * p, p * q, math.sqrt(1 + p * p + q * q)
    dmap = np.array([1.0, 1.0])
    v = dmap[1] * n / math.sqrt(E)
    u = dmap[0] * math.sqrt(E) + F / math.sqrt(E) * dmap[1]
    u, v = u / math.hypot(u, v), v / math.hypot(u, v)
    cross = 2 * a / math.sqrt(1 + slope ** 2)
    assert abs(_tensor_load(t, u, v)) < 0.03 * cross
    assert _tensor_load(t, v, -u) == pytest.approx(cross, rel=0.03)
    assert t.aux[CXX, j, i] > 0.4 * cross and t.aux[CYY, j, i] > 0.4 * cross     # what a diagonal-only tensor reads


def _gully_run(diagonal: bool, curvature: bool = True):
    """A block sliding down a straight gully 8 degrees steeper than its friction angle, along x or at 45 degrees;
    ``curvature=False`` zeroes the bed's curvature tensor (what a flow along a straight gully should feel)."""
    n = 90
    x = (np.arange(n) + 0.5) * DX
    X, Y = np.meshgrid(x, x)
    if diagonal:
        along, across = (X + Y) / math.sqrt(2), (X - Y) / math.sqrt(2)
    else:
        along, across = X, Y - x.mean()
    slope = math.tan(math.radians(33.0))
    t = Terrain.from_dem(0.05 * across ** 2 - slope * along, dx=DX)
    if not curvature:
        aux = t.aux.copy()
        aux[[CXX, CYY, CXY]] = 0.0
        t = dataclasses.replace(t, aux=aux)
    r2 = (along - 20.0) ** 2 / 16.0 + across ** 2 / 4.0
    h0 = np.where(r2 < 1.0, 1.0 - r2, 0.0)
    r = simulate(Scene(t, h0, boundary="open"), Material(phi_bed=25.0, rheology="coulomb"), 4.0,
                 stop_at_rest=False)
    assert r.mass_error < 1e-12 and r.mass_outflow == 0.0
    vol = r.depth * t.cell_area
    return float((vol * along).sum() / vol.sum()) - 20.0


@pytest.mark.parametrize("diagonal", [False, True])
def test_a_block_sliding_down_a_straight_gully_feels_no_curvature(diagonal):
    """The gully is curved only across: its floor is straight, so the centripetal load of a flow along it is nil
    and the slide is the one without curvature, whichever way the gully runs across the grid.  (Without the twist
    term the diagonal gully's block came 9 % short.)"""
    slide = 0.5 * 9.81 * (math.sin(math.radians(33.0)) - math.tan(math.radians(25.0)) * math.cos(math.radians(33.0)))
    travelled = _gully_run(diagonal)
    assert travelled > 0.8 * slide * 4.0 ** 2       # most of a block's slide on the plane of the gully floor
    assert travelled == pytest.approx(_gully_run(diagonal, curvature=False), rel=0.01)
