"""Built-in scenes that run in seconds: what ``runout scene NAME`` runs.

Each entry returns ``(scene, material, t_end, deposit_threshold, release_x, description)``.
"""

from __future__ import annotations

import numpy as np

from solver import Material, Scene, Terrain

SAND = dict(phi_bed=29.0, phi_int=40.0, rho=1600.0)   # Denlinger & Iverson (2001), Table 1


def collapse(dx: float = 0.005):
    """A 10 cm wide, 5 cm tall square column of dry sand released on a flat Formica-like bed (2-D)."""
    n = int(round(0.6 / dx))
    t = Terrain.from_dem(np.zeros((n, n)), dx=dx, x0=-0.3, y0=-0.3)
    X, Y = np.meshgrid(t.x, t.y)
    h0 = np.where((np.abs(X) < 0.05) & (np.abs(Y) < 0.05), 0.05, 0.0)
    return (Scene(t, h0), Material(**SAND), 10.0, 1e-3, 0.0,
            "granular collapse: 10 x 10 x 5 cm sand column on a flat bed")


def slope(dx: float = 0.005):
    """Sand wedge behind a gate on a 31.4 deg plane that bends into a horizontal runout (1-D flume section)."""
    nx = int(round(1.6 / dx))
    t = Terrain.profile((31.4, 0.0), breaks=(1.0,), radii=(0.1,), nx=nx, dx=dx)
    gate = 0.625
    # level-topped wedge against a vertical gate: bed-normal depth 3.59 cm at the gate, 8.1 cm long on the bed
    h0 = np.clip(0.0359 * (t.x - (gate - 0.081)) / 0.081, 0.0, None)
    h0 = np.where(t.x < gate, h0, 0.0)
    return (Scene(t, h0[None, :]), Material(**SAND), 5.0, 1e-3, float(t.x[h0 > 0].mean()),
            "sand wedge released on a 31.4 deg plane into a horizontal runout")


SCENES = {"collapse": collapse, "slope": slope}
