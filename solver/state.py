"""Named indices of the state, the per-cell terrain fields and the per-face geometry.

Numba freezes module-level integers as compile-time constants, so kernels index ``q[HU, j, i]`` at no cost.

State ``q[k, j, i]`` (conserved, per unit bed area):
    H   bed-normal depth h (m)
    HU  h u, momentum along the cell's x axis (m^2/s)
    HV  h v, momentum along the cell's y axis (m^2/s)
    HL  h lambda, basal pore-pressure ratio carried as a tracer (m)

Terrain fields ``aux[k, j, i]``:
    GX, GY, GZ  gravity components in the cell's bed frame (m/s^2)
    CXX, CYY    bed curvature along x and y (1/m), positive where the bed is concave-up
    INVA        1 / (true bed area of the cell) (1/m^2)

Face geometry ``fx[k, j, f]`` (x faces, f = 0..nx) and ``fy[k, f, i]`` (y faces, f = 0..ny):
    LEN   face length along the bed (m)
    DIST  bed distance between the centres of the two cells that share the face (m)

Face fluxes ``F[j, k, f]`` (x faces) and ``G[f, k, i]`` (y faces) returned by the sweeps, in the face's
normal/tangential frame (the component index sits in the middle so that one row of faces is one contiguous
2-D block, which lets the vector pass of the sweeps use a single base pointer):
    FH, FN, FT, FL  mass, normal momentum, tangential momentum and tracer flux seen by the left (lower) cell
    FJ              normal-momentum jump: the right (upper) cell sees FN + FJ.  Zero except on faces held by
                    static Coulomb friction, where each side feels its own hydrostatic pressure (the bed takes up
                    the difference).
    FS              ``|S| L / A`` of the face (time-step bound)
    FX              1 where the vector pass left the face to the scalar pass (walls, faces at rest), else 0

Packed primitives ``P[j, k, i]`` written once per stage by ``cell_coefficients`` for the vector pass:
    PH, PU, PV, PLAM, PKG, PINVA, PWALL   depth, velocities, lambda, kappa g_z, 1/area, wall flag (0/1)
    PSTRESS   (1 - lambda) g_z h, the effective basal normal stress per unit density (transverse shear)
    PBAND     dead band of velocity differences, DIV_TOL (|u| + |v| + sqrt(g_z h)) (k switch, shear switch)
"""

H, HU, HV, HL = 0, 1, 2, 3
NSTATE = 4

GX, GY, GZ, CXX, CYY, INVA = 0, 1, 2, 3, 4, 5
NAUX = 6

LEN, DIST = 0, 1
NFACE = 2

FH, FN, FT, FL, FJ, FS, FX = 0, 1, 2, 3, 4, 5, 6
NFLUX = 7

PH, PU, PV, PLAM, PKG, PINVA, PWALL, PSTRESS, PBAND = 0, 1, 2, 3, 4, 5, 6, 7, 8
NPRIM = 9
