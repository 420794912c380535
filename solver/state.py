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
    CXY         twist of the bed (1/m): the off-diagonal term of its curvature tensor, so that a flow along
                (u, v) feels the normal curvature (C_xx u^2 + 2 C_xy u v + C_yy v^2) / |v|^2

Face geometry ``fx[k, j, f]`` (x faces, f = 0..nx) and ``fy[k, f, i]`` (y faces, f = 0..ny):
    LEN   face length along the bed (m)
    DIST  bed distance between the centres of the two cells that share the face (m)

Face fluxes ``F[j, c, f]`` (x faces) and ``G[f, c, i]`` (y faces), in the face's normal/tangential frame (the
component index sits in the middle so that one row of faces is one contiguous block; the first-order row sweep
keeps the same components in its scratch rows):
    FH, FN, FT, FL  mass, normal momentum, tangential momentum and tracer flux through the face (both sides
                    see the same: a face held by static friction carries no mass but transmits a normal stress)
    FC              1 where the face carries no mass: a wall or a face held by static friction (the cells beside
                    it lose their momentum into it, solver.sources.no_penetration)
    FS              ``|S| L / A`` of the face (time-step bound; row sweep)
    FX              1 where the row sweep's vector pass left the face to its scalar pass (walls, faces that touch
                    resting material)

Packed primitives ``P[j, k, i]`` that the second-order passes (:mod:`solver.muscl`) write once per stage for the
transverse-shear source:
    PU, PV    velocities
    PSTRESS   (1 - lambda) g_z h, the effective basal normal stress per unit density
    PBAND     dead band of velocity differences (solver.sources.dead_band)
    PSIG      |v| + 2c, the cell's dry-front speed (solver.sources.signal_speed), for the speed limit
and, for the vector pass over faces (solver.muscl.x_fluxes), everything a face reads of a cell, so that its loop
reads one array: the depth ``PH``, ``PKG`` (kappa g_z), ``PLAM`` (lambda), and the static ``PWALL`` (1 on a
wall), ``PINVA``, ``PGX``, ``PGY``, ``PGZ`` (copies of the terrain's, written once per run); and what the update
would otherwise divide or take a root for in every cell and stage: the area ``PAREA``, the inverse distances
across the cell ``PIDX``, ``PIDY`` (between its two x faces', its two y faces' neighbours) and ``PGBED``, the
magnitude of the gravity along the bed.  A pass over faces first reconstructs every cell once along its
direction: ``PLO_H``, ``PLO_N``, ``PLO_T`` are the cell's MUSCL state (depth, normal and tangential velocity) at
its low face, ``PHI_H``, ``PHI_N``, ``PHI_T`` at its high face (solver.faces.cell_face_states), from the static
widths of the cell along x and y, ``PWX``, ``PWY`` (the mean of the distances to its two neighbours).
"""

H, HU, HV, HL = 0, 1, 2, 3
NSTATE = 4

GX, GY, GZ, CXX, CYY, INVA, CXY = 0, 1, 2, 3, 4, 5, 6
NAUX = 7

LEN, DIST = 0, 1
NFACE = 2

FH, FN, FT, FL, FC, FS, FX = 0, 1, 2, 3, 4, 5, 6
NFLUX = 7

PU, PV, PSTRESS, PBAND, PSIG, PH, PKG, PLAM, PWALL, PINVA, PGX, PGY, PGZ, PAREA, PIDX, PIDY, PGBED = range(17)
PLO_H, PLO_N, PLO_T, PHI_H, PHI_N, PHI_T, PWX, PWY = range(17, 25)
NPRIM = 25

# How a face is held by static friction (solver.faces): not at all, between two resting cells, or with only the
# left / right cell at rest (the moving side meets a wall)
NOT_HELD, HELD_BOTH, HELD_LEFT, HELD_RIGHT = 0, 1, 2, 3

# Lateral stress (earth-pressure) modes of Material.earth_pressure, as the kernels receive them
MODE_SWITCHING, MODE_ACTIVE, MODE_PASSIVE, MODE_ISOTROPIC = 0, 1, 2, 3
EARTH_PRESSURE_MODES = {"switching": MODE_SWITCHING, "active": MODE_ACTIVE, "passive": MODE_PASSIVE,
                        "isotropic": MODE_ISOTROPIC}

# Dead band of the k switch and of the transverse-shear switch: a velocity difference across a cell smaller than
# DIV_TOL (|u| + |v| + sqrt(g_z h)) counts as none (see solver.sources.dead_band)
DIV_TOL = 1e-3

# Columns of the per-row statistics ``stats[j, :]`` that every step writes:
#   ST_HMIN     least depth of the row (negative: the step broke positivity and is retried)
#   ST_MOVING   1 if any cell of the row thicker than the film depth (Setup.h_film) has momentum
#   ST_CHANGED  1 if the depth of any cell of the row changed, other than in films below the film depth
#   ST_KE       kinetic energy per unit density of the cells thicker than the film depth, sum of h |v|^2 / 2 times
#               the cell area (m^5/s^2)
#   ST_ILO/IHI  first and last column holding mass (ILO > IHI: none)
#   ST_CLIPPED  volume of round-off negative depths set to zero (m^3)
#   ST_OUT      volume flux out of open domain edges (m^3/s; first-order row sweep)
#   ST_RATE_X   largest |S| L / A of the row's x faces (1/s; first-order row sweep)
#   ST_MOVING_VOL  volume of the row's cells that have momentum, films included (m^3)
ST_HMIN, ST_MOVING, ST_CHANGED, ST_KE, ST_ILO, ST_IHI, ST_CLIPPED, ST_OUT, ST_RATE_X, ST_MOVING_VOL = range(10)
NSTAT = 10
