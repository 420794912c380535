"""Terrain: the bed, its local frames and the exact geometry the finite-volume update needs.

Two descriptions, both first-class (``physics.md`` section 1):

* **Bed-fitted profile** (:meth:`Terrain.plane`, :meth:`Terrain.profile`): x is distance along the bed, the slope
  angle theta(x) is piecewise constant on planes joined by circular arcs, y is the flat cross-slope axis.  The grid
  is regular on the bed, so the metric is exact: ``g_x = g sin(theta)``, ``g_y = 0``, ``g_z = g cos(theta)`` and
  the curvature ``1/r_x = -d(theta)/dx`` (positive where the bed is concave-up).  The cell curvature is the exact
  cell average ``(theta(x_w) - theta(x_e)) / dx``.
* **DEM** (:meth:`Terrain.from_dem`, :meth:`Terrain.from_file`): elevation z[j, i] on a regular map grid.  Each cell
  has its own orthonormal bed frame from the local gradient (b_x, b_y) (central differences):
  ``g_x = -g b_x/sqrt(1+b_x^2)``, ``g_y = -g b_y/(sqrt(1+b_x^2) sqrt(1+b_x^2+b_y^2))``,
  ``g_z = g/sqrt(1+b_x^2+b_y^2)``.  The cell's true bed area is ``dx dy sqrt(1+b_x^2+b_y^2)``, x faces are
  ``dy sqrt(1+b_y^2)`` long and y faces ``dx sqrt(1+b_x^2)``, so a planar DEM inclined along x reproduces the
  bed-fitted plane exactly.  Curvature between neighbouring facets follows the paper:
  ``C = tan(dtheta/2) / (ds/2)`` with ``dtheta`` the change of facet angle and ``ds`` the bed distance between
  facet midpoints, the curvature of the profile along each map axis; the cell's tensor follows from them below.

On a DEM the curvature tensor ``(C_xx, C_xy, C_yy)`` is the second fundamental form of the surface on the cell
frame's axes (x along map x, y the bed-parallel normal to it), so that the centripetal load
``C_xx u^2 + 2 C_xy u v + C_yy v^2`` is the normal curvature along the flow whatever its direction on the grid.
With ``E = 1 + b_x^2``, ``F = b_x b_y``, ``G = 1 + b_y^2``, ``n^2 = 1 + b_x^2 + b_y^2``:
``C_xx = z_xx / (E n)``, ``C_xy = (z_xy - z_xx F / E) / n^2``, ``C_yy = (z_xx F^2 / E - 2 z_xy F + z_yy E) / n^3``,
where the paper's facet curvatures along x and y stand for ``z_xx / E^(3/2)`` and ``z_yy / G^(3/2)`` and
``z_xy`` is a central difference.  Without the twist term, a flow down a gully running diagonally across the grid
feels the gully's cross-curvature as if it were turning (``docs/real_terrain.md``).

Known limits of the DEM frame: momentum components of neighbouring cells are exchanged without rotating them
into each other's frames (exact on planes and on surfaces that curve along one map axis only, small where slopes
change slowly over a cell); the diagonal curvatures are the paper's facet formula and the twist a central
difference, so the tensor is a mixed estimate, exact on planes and on quadrics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .state import CXX, CXY, CYY, DIST, GX, GY, GZ, INVA, LEN, NAUX, NFACE

G = 9.81


# what an ESRI ASCII grid may hold, and the bounds its reader keeps
ASCII_KEYS = ("ncols", "nrows", "xllcorner", "yllcorner", "xllcenter", "yllcenter", "cellsize", "nodata_value")
MAX_DEM_CELLS = 4e8             # 20 000 x 20 000
MAX_BYTES_PER_VALUE = 64        # digits, sign, exponent and separators of one value, generously


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return value


def _count(name: str, value) -> int:
    if int(value) != value or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


@dataclass(frozen=True, eq=False)
class Terrain:
    """Bed geometry on a regular grid of ``ny x nx`` cells (y along axis 0, x along axis 1).

    Attributes
    ----------
    x, y : 1-D arrays of cell-centre coordinates (m), along the bed (profile/plane) or on the map (DEM).
    z : (ny, nx) bed elevation at cell centres (m).
    horizontal : (ny, nx) horizontal distance of cell centres from x = 0 along x (m): the run of a travel angle.
    dx, dy : cell size (m), along the bed (profile) or on the map (DEM).
    aux, fx, fy : packed per-cell and per-face geometry, indexed by the names in :mod:`solver.state`.
    frame : ``"bed"`` or ``"map"``.
    curved : whether any cell has non-zero curvature (the solver skips the centripetal term otherwise).
    valid : (ny, nx) bool, False on a DEM's NODATA cells (None: every cell holds data).  A scene lets mass leave
        through them or walls them off (:class:`~solver.scene.Scene`, ``outside``).
    crs : the map's coordinate reference system as WKT (from a ``.prj`` beside an ESRI ASCII grid, or a GeoTIFF's
        own), carried to every output; ``""`` when unknown.
    """

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    horizontal: np.ndarray
    dx: float
    dy: float
    aux: np.ndarray = field(repr=False)
    fx: np.ndarray = field(repr=False)
    fy: np.ndarray = field(repr=False)
    frame: str = "bed"
    g: float = G
    description: str = ""
    valid: np.ndarray | None = field(default=None, repr=False)
    crs: str = field(default="", repr=False)

    def __post_init__(self):
        g = float(self.g) if isinstance(self.g, (int, float)) and not isinstance(self.g, bool) else math.nan
        if not (math.isfinite(g) and 0.0 < g <= 1000.0):
            raise ValueError(f"g must be a gravitational acceleration in (0, 1000] m/s^2, got {self.g!r}")
        for name in ("x", "y"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"the cell centres' {name} coordinates must be finite (check the grid's origin, "
                                 f"x0 / y0 / x_min)")
        for name in ("aux", "fx", "fy"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError("z: the bed's slopes, areas or curvatures overflow (elevation differences of "
                                 f"{float(np.ptp(self.z)):.3g} m across the grid); give elevations in metres")

    @property
    def shape(self) -> tuple[int, int]:
        return self.aux.shape[1], self.aux.shape[2]

    @property
    def valid_mask(self) -> np.ndarray:
        """``valid``, or all True where every cell holds data."""
        return np.ones(self.shape, dtype=bool) if self.valid is None else self.valid

    @property
    def curved(self) -> bool:
        return bool(np.any(self.aux[CXX] != 0.0) or np.any(self.aux[CYY] != 0.0) or np.any(self.aux[CXY] != 0.0))

    @property
    def cell_area(self) -> np.ndarray:
        """True bed area of each cell (m^2)."""
        return 1.0 / self.aux[INVA]

    @property
    def slope_deg(self) -> np.ndarray:
        """Local bed slope angle (degrees) from the bed-normal gravity component."""
        return np.degrees(np.arccos(np.clip(self.aux[GZ] / self.g, -1.0, 1.0)))

    def cell_index(self, x: float, y: float = 0.0) -> tuple[int, int]:
        """(j, i) of the cell whose centre is nearest to (x, y)."""
        i = int(np.argmin(np.abs(self.x - x)))
        j = int(np.argmin(np.abs(self.y - y)))
        return j, i

    # ------------------------------------------------------------------ bed-fitted
    @classmethod
    def plane(cls, slope_deg: float, nx: int, ny: int = 1, dx: float = 0.01, dy: float | None = None,
              x_min: float = 0.0, g: float = G) -> "Terrain":
        """A bed-fitted inclined plane: x down the slope of ``slope_deg`` degrees, y across it."""
        return cls.profile(slopes_deg=(slope_deg,), breaks=(), radii=(), nx=nx, ny=ny, dx=dx, dy=dy,
                           x_min=x_min, g=g)

    @classmethod
    def profile(cls, slopes_deg, breaks=(), radii=(), *, nx: int, ny: int = 1, dx: float, dy: float | None = None,
                x_min: float = 0.0, g: float = G) -> "Terrain":
        """Planes of slope ``slopes_deg[k]`` (degrees, positive down +x) joined by circular arcs.

        ``breaks[k]`` is the bed coordinate (m) of the middle of the arc between plane k and plane k+1, and
        ``radii[k]`` its radius (m); the arc is ``radii[k] * |delta theta|`` long and centred on the break.
        The grid spans ``x_min .. x_min + nx dx`` along the bed and ``-ny dy/2 .. ny dy/2`` across it.
        """
        slopes = [float(s) for s in slopes_deg]
        breaks = [float(b) for b in breaks]
        radii = [float(r) for r in radii]
        if not slopes:
            raise ValueError("slopes_deg must hold at least one slope angle")
        for k, s in enumerate(slopes):
            if not math.isfinite(s) or not -89.0 < s < 89.0:
                raise ValueError(f"slopes_deg[{k}] must lie in (-89, 89) degrees, got {s}")
        if len(breaks) != len(slopes) - 1 or len(radii) != len(slopes) - 1:
            raise ValueError(f"breaks and radii must each hold len(slopes_deg) - 1 = {len(slopes) - 1} values, "
                             f"got {len(breaks)} and {len(radii)}")
        for k, r in enumerate(radii):
            _positive(f"radii[{k}]", r)
        nx, ny = _count("nx", nx), _count("ny", ny)
        dx = _positive("dx", dx)
        dy = dx if dy is None else _positive("dy", dy)
        th = np.radians(slopes)
        arcs = []  # (start, end, theta_start, theta_end)
        for k, (b, r) in enumerate(zip(breaks, radii)):
            half = 0.5 * r * abs(th[k + 1] - th[k])
            arcs.append((b - half, b + half, th[k], th[k + 1]))
        for k in range(1, len(arcs)):
            if arcs[k][0] < arcs[k - 1][1]:
                raise ValueError(f"breaks[{k}] = {breaks[k]} m: its arc overlaps the previous one; breaks must "
                                 f"increase by at least the half-lengths of their arcs")

        def theta(s: np.ndarray) -> np.ndarray:
            out = np.full_like(s, th[0])
            for k, (a, b, t0, t1) in enumerate(arcs):
                out = np.where(s >= b, th[k + 1], out)
                inside = (s > a) & (s < b)
                out = np.where(inside, t0 + (t1 - t0) * (s - a) / (b - a), out)
            return out

        x = x_min + (np.arange(nx) + 0.5) * dx
        y = (np.arange(ny) + 0.5) * dy - 0.5 * ny * dy
        edges = x_min + np.arange(nx + 1) * dx
        th_c = theta(x)
        curv = (theta(edges[:-1]) - theta(edges[1:])) / dx
        # elevation and horizontal distance from x = 0 by fine quadrature of sin/cos theta along the bed
        sub = 16
        s_fine = np.linspace(min(0.0, x_min), edges[-1], sub * (nx + 1) + 1)
        t_fine = theta(s_fine)
        ds = np.diff(s_fine)
        zf = np.concatenate([[0.0], np.cumsum(-0.5 * (np.sin(t_fine[1:]) + np.sin(t_fine[:-1])) * ds)])
        hf = np.concatenate([[0.0], np.cumsum(0.5 * (np.cos(t_fine[1:]) + np.cos(t_fine[:-1])) * ds)])
        z0 = np.interp(0.0, s_fine, zf)
        h0 = np.interp(0.0, s_fine, hf)
        z_c = np.interp(x, s_fine, zf) - z0
        h_c = np.interp(x, s_fine, hf) - h0

        aux = np.zeros((NAUX, ny, nx))
        aux[GX] = g * np.sin(th_c)[None, :]
        aux[GY] = 0.0
        aux[GZ] = g * np.cos(th_c)[None, :]
        aux[CXX] = curv[None, :]
        aux[INVA] = 1.0 / (dx * dy)
        fx = np.empty((NFACE, ny, nx + 1))
        fx[LEN], fx[DIST] = dy, dx
        fy = np.empty((NFACE, ny + 1, nx))
        fy[LEN], fy[DIST] = dx, dy
        desc = "plane %.4g deg" % slopes[0] if len(slopes) == 1 else \
            "profile " + " / ".join("%.4g" % s for s in slopes) + " deg"
        return cls(x=x, y=y, z=np.broadcast_to(z_c, (ny, nx)).copy(),
                   horizontal=np.broadcast_to(h_c, (ny, nx)).copy(), dx=dx, dy=dy, aux=aux, fx=fx, fy=fy,
                   frame="bed", g=g, description=desc)

    # ------------------------------------------------------------------ DEM
    @classmethod
    def from_dem(cls, z, dx: float, dy: float | None = None, x0: float = 0.0, y0: float = 0.0,
                 g: float = G, nodata: bool = False, crs: str = "") -> "Terrain":
        """Terrain from elevations ``z[j, i]`` (m) on a map grid; x along axis 1, y along axis 0.

        ``x0, y0`` are the map coordinates of the grid's lower-left corner; cell centres lie at
        ``x0 + (i + 1/2) dx`` and ``y0 + (j + 1/2) dy``.  ``nodata=True`` accepts NaN elevations as NODATA cells
        (``valid`` is False there): their geometry is that of the nearest data cell's elevation, the slopes of the
        data cells beside them are one-sided differences within the data, and no curvature is taken across the
        edge of the data (a flat continuation would read as a kink of the full slope angle).  ``crs``: WKT.
        """
        z = np.asarray(z, dtype=float)
        if z.ndim != 2:
            raise ValueError(f"z must be a 2-D array z[j, i], got shape {z.shape}")
        ny, nx = z.shape
        if nx < 1 or ny < 1:
            raise ValueError(f"z must hold at least one cell, got shape {z.shape}")
        bad = ~np.isfinite(z)
        valid = None
        if bad.any():
            j, i = np.argwhere(bad)[0]
            if not nodata or np.isinf(z).any():
                raise ValueError(f"z holds {int(bad.sum())} NaN or infinite elevations (first at row {j} counted "
                                 f"from the south, column {i} from the west); every elevation must be a finite "
                                 f"number{'' if nodata else ' (NaN marks NODATA only with nodata=True)'}")
            if bad.all():
                raise ValueError("z: every cell is NODATA")
            valid = ~bad
            z = _fill_nearest(z, valid)
        dx = _positive("dx", dx)
        dy = dx if dy is None else _positive("dy", dy)
        with np.errstate(over="ignore", invalid="ignore"):   # an overflow is refused by __post_init__
            bx = _gradient(z, dx, 1, valid) if nx > 1 else np.zeros_like(z)
            by = _gradient(z, dy, 0, valid) if ny > 1 else np.zeros_like(z)
            sx = np.sqrt(1.0 + bx * bx)
            n = np.sqrt(1.0 + bx * bx + by * by)
            aux = np.zeros((NAUX, ny, nx))
            aux[GX] = -g * bx / sx
            aux[GY] = -g * by / (sx * n)
            aux[GZ] = g / n
            aux[INVA] = 1.0 / (dx * dy * n)
            # the curvature tensor in the cell's frame, the second fundamental form on its axes (module docstring),
            # with the paper's facet curvatures standing for z_xx / E^(3/2) and z_yy / G^(3/2)
            kx = _facet_curvature(z, dx, axis=1)
            ky = _facet_curvature(z, dy, axis=0)
            zxy = _twist(z, dx, dy)
            if valid is not None:       # no curvature across the edge of the data, where z is only a fill
                kx = np.where(_interior(valid, 1), kx, 0.0)
                ky = np.where(_interior(valid, 0), ky, 0.0)
                zxy = np.where(_interior(valid, 1) & _interior(valid, 0) & _corners(valid), zxy, 0.0)
            E, F, G_ = sx * sx, bx * by, 1.0 + by * by
            aux[CXX] = kx * sx / n
            aux[CXY] = (zxy - kx * sx * F) / (n * n)
            aux[CYY] = (kx * sx * F * F - 2.0 * zxy * F + ky * G_ ** 1.5 * E) / n ** 3

            lx = dy * np.sqrt(1.0 + by * by)      # length of x faces, per cell
            ly = dx * sx                          # length of y faces, per cell
            fx = np.empty((NFACE, ny, nx + 1))
            fx[LEN] = _face_mean(lx, axis=1)
            fx[DIST] = _face_mean(dx * sx, axis=1)
            fy = np.empty((NFACE, ny + 1, nx))
            fy[LEN] = _face_mean(ly, axis=0)
            fy[DIST] = _face_mean(dy * np.sqrt(1.0 + by * by), axis=0)
        x = x0 + (np.arange(nx) + 0.5) * dx
        y = y0 + (np.arange(ny) + 0.5) * dy
        desc = f"DEM {ny}x{nx}, {dx:g} m" + ("" if valid is None else f", {int(bad.sum())} NODATA cells")
        return cls(x=x, y=y, z=z.copy(), horizontal=np.broadcast_to(x - x0, (ny, nx)).copy(), dx=dx, dy=dy,
                   aux=aux, fx=fx, fy=fy, frame="map", g=g, description=desc, valid=valid, crs=str(crs))

    @classmethod
    def from_file(cls, path, dx: float | None = None, g: float = G) -> "Terrain":
        """Read a DEM: ESRI ASCII grid (``.asc``, its CRS from a ``.prj`` beside it), GeoTIFF (``.tif``, needs the
        ``geo`` extra), or a ``.npy`` array (then ``dx`` is required).

        NODATA cells (the header's ``NODATA_value``, ``nan`` in the grid, a GeoTIFF's mask) become cells that are
        not ``valid`` (:meth:`from_dem` with ``nodata=True``).
        """
        path = Path(path)
        if not path.exists():
            raise ValueError(f"no such DEM file {str(path)!r}")
        if path.suffix.lower() == ".npy":
            if dx is None:
                raise ValueError("dx: a .npy DEM carries no cell size; pass dx (m) > 0")
            if not path.is_file():
                raise ValueError(f"path: {str(path)!r} is not a regular file")
            try:
                z = np.load(path, mmap_mode="r", allow_pickle=False)
            except (ValueError, OSError, EOFError):
                raise ValueError(f"{path}: not a NumPy .npy array of elevations") from None
            if z.size > MAX_DEM_CELLS:
                raise ValueError(f"{path}: {z.size:,} cells exceed the {MAX_DEM_CELLS:.0e} a DEM may hold")
            return cls.from_dem(np.array(z, dtype=float), dx=dx, g=g, nodata=True)
        if path.suffix.lower() in (".tif", ".tiff"):
            try:
                import rasterio  # optional: pip install .[geo]
            except ImportError as exc:
                raise ValueError("path: reading GeoTIFF needs the optional geo extra (pip install '.[geo]')") from exc
            with rasterio.open(path) as src:
                z = src.read(1, masked=True)
                if np.ma.is_masked(z):
                    z = z.filled(np.nan)
                t = src.transform
                if t.b != 0.0 or t.d != 0.0 or t.e >= 0.0:
                    raise ValueError(f"{path}: only north-up GeoTIFFs without rotation are read (transform {t})")
                return cls.from_dem(np.asarray(z, float)[::-1], dx=abs(t.a), dy=abs(t.e),
                                    x0=t.c, y0=t.f + t.e * src.height, g=g, nodata=True,
                                    crs=src.crs.to_wkt() if src.crs else "")
        return cls._from_ascii(path, g)

    @classmethod
    def _from_ascii(cls, path: Path, g: float) -> "Terrain":
        """An ESRI ASCII grid, read with bounds: a regular file only, a header of at most 8 short ``KEY VALUE``
        lines, a grid of at most :data:`MAX_DEM_CELLS` cells, and no more bytes than such a grid can take.  No
        error quotes the file's contents (a DEM path pointed at a system file must not print it)."""
        if not path.is_file():
            raise ValueError(f"path: {str(path)!r} is not a regular file (an ESRI ASCII grid, .npy or GeoTIFF)")
        header = {}
        with open(path, "rb") as fh:
            for n in range(8):
                pos = fh.tell()
                raw = fh.readline(256)
                parts = raw.split()
                if len(parts) != 2 or parts[0][:1].isdigit() or parts[0][:1] in (b"-", b"+", b"."):
                    fh.seek(pos)
                    break
                key = parts[0].decode("ascii", "replace").lower()
                if key not in ASCII_KEYS:
                    raise ValueError(f"{path}: header line {n + 1} is not an ESRI ASCII header line (one of "
                                     f"{', '.join(ASCII_KEYS)} and a number); is this a DEM?")
                try:
                    header[key] = float(parts[1])
                except ValueError:
                    raise ValueError(f"{path}: header line {n + 1} ({key}) must hold a number") from None
            for key in ("ncols", "nrows", "cellsize"):
                if key not in header:
                    raise ValueError(f"{path}: ESRI ASCII header lacks {key!r}; is this a DEM?")
            nrows, ncols = header["nrows"], header["ncols"]
            if not (nrows == int(nrows) >= 1 and ncols == int(ncols) >= 1 and nrows * ncols <= MAX_DEM_CELLS):
                raise ValueError(f"{path}: nrows and ncols must be whole numbers >= 1 with at most "
                                 f"{MAX_DEM_CELLS:.0e} cells, got {nrows:g} x {ncols:g}")
            nrows, ncols = int(nrows), int(ncols)
            limit = pos + nrows * ncols * MAX_BYTES_PER_VALUE
            if path.stat().st_size > limit:
                raise ValueError(f"{path}: {path.stat().st_size:,} bytes is more than a {nrows} x {ncols} grid can "
                                 f"hold ({MAX_BYTES_PER_VALUE} bytes a value at most); is this a DEM?")
            try:
                data = np.loadtxt(fh, dtype=float, ndmin=2)
            except ValueError:
                raise ValueError(f"{path}: the grid below the header must hold numbers only, {nrows} rows of "
                                 f"{ncols}") from None
        if data.shape != (nrows, ncols):
            raise ValueError(f"{path}: header says {nrows} rows x {ncols} columns, data has {data.shape}")
        x0 = header.get("xllcorner", header.get("xllcenter", 0.0))
        y0 = header.get("yllcorner", header.get("yllcenter", 0.0))
        if "xllcenter" in header:
            x0 -= 0.5 * header["cellsize"]
            y0 -= 0.5 * header["cellsize"]
        nodata = header.get("nodata_value")
        if nodata is not None:
            data = np.where(data == nodata, np.nan, data)
        return cls.from_dem(data[::-1], dx=header["cellsize"], x0=x0, y0=y0, g=g, nodata=True,  # rows run N to S
                            crs=read_prj(path))


MAX_PRJ_BYTES = 65536


def read_prj(path: Path) -> str:
    """The WKT of the ``.prj`` file beside ``path`` ("" if there is none).  Read with a bound, and never quoted."""
    prj = Path(path).with_suffix(".prj")
    if not prj.is_file():
        return ""
    if prj.stat().st_size > MAX_PRJ_BYTES:
        raise ValueError(f"{prj}: more than {MAX_PRJ_BYTES} bytes; not a projection file")
    try:
        return prj.read_text(encoding="utf-8", errors="strict").strip()
    except UnicodeDecodeError:
        raise ValueError(f"{prj}: not a text projection file (WKT)") from None


def write_ascii_grid(path, z, dx: float, x0: float = 0.0, y0: float = 0.0, nodata: float = -9999.0,
                     crs: str = "") -> None:
    """Write ``z[j, i]`` (j increasing northwards) as an ESRI ASCII grid; NaN as ``nodata``; with ``crs`` (WKT)
    also the ``.prj`` beside it."""
    z = np.asarray(z, float)
    with open(path, "w") as fh:
        fh.write(f"ncols {z.shape[1]}\nnrows {z.shape[0]}\nxllcorner {float(x0)!r}\nyllcorner {float(y0)!r}\n"
                 f"cellsize {float(dx)!r}\nNODATA_value {float(nodata)!r}\n")
        np.savetxt(fh, np.where(np.isfinite(z), z, nodata)[::-1], fmt="%.10g")
    if crs:
        Path(path).with_suffix(".prj").write_text(crs)


def _fill_nearest(z: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """``z`` with every NODATA cell given the elevation of its nearest data cell."""
    from scipy.ndimage import distance_transform_edt
    _, (jj, ii) = distance_transform_edt(~valid, return_indices=True)
    return z[jj, ii]


def _interior(valid: np.ndarray, axis: int) -> np.ndarray:
    """Data cells whose two neighbours along ``axis`` are data cells too (the grid's edge counts as data)."""
    v = np.moveaxis(valid, axis, -1)
    lo = np.concatenate([v[..., :1], v[..., :-1]], axis=-1)
    hi = np.concatenate([v[..., 1:], v[..., -1:]], axis=-1)
    return np.moveaxis(v & lo & hi, -1, axis)


def _gradient(z: np.ndarray, d: float, axis: int, valid: np.ndarray | None) -> np.ndarray:
    """Central differences along ``axis`` (one-sided at the grid's edges, :func:`numpy.gradient`); with ``valid``,
    a data cell beside NODATA takes the one-sided difference within the data, and one with no data neighbour
    along ``axis`` 0."""
    grad = np.gradient(z, d, axis=axis)
    if valid is None:
        return grad
    a, g, v = (np.moveaxis(x, axis, -1) for x in (z, grad, valid))
    has_lo = np.zeros_like(v)
    has_hi = np.zeros_like(v)
    has_lo[..., 1:] = v[..., :-1]
    has_hi[..., :-1] = v[..., 1:]
    step = np.diff(a, axis=-1) / d
    fwd = np.concatenate([step, np.zeros_like(step[..., :1])], axis=-1)
    bwd = np.concatenate([np.zeros_like(step[..., :1]), step], axis=-1)
    g = np.where(has_lo & has_hi, g, np.where(has_hi, fwd, np.where(has_lo, bwd, 0.0)))
    g = np.where(v, g, np.moveaxis(grad, axis, -1))
    return np.moveaxis(g, -1, axis)


def _face_mean(per_cell: np.ndarray, axis: int) -> np.ndarray:
    """Values on the n+1 faces along ``axis``: the mean of the two cells, the cell's own value at the edges."""
    a = np.moveaxis(per_cell, axis, -1)
    out = np.concatenate([a[..., :1], 0.5 * (a[..., 1:] + a[..., :-1]), a[..., -1:]], axis=-1)
    return np.moveaxis(out, -1, axis)


def _twist(z: np.ndarray, dx: float, dy: float) -> np.ndarray:
    """The mixed derivative ``d^2 z / dx dy`` by central differences over the four diagonal neighbours (0 on the
    grid's edge rows and columns, where the stencil is incomplete)."""
    out = np.zeros_like(z)
    if z.shape[0] >= 3 and z.shape[1] >= 3:
        out[1:-1, 1:-1] = (z[2:, 2:] - z[2:, :-2] - z[:-2, 2:] + z[:-2, :-2]) / (4.0 * dx * dy)
    return np.where(np.abs(out) * dx * dy < 1e-12 * (1.0 + np.abs(z)), 0.0, out)   # a plane's round-off


def _second_difference(z: np.ndarray, dx: float) -> np.ndarray:
    """``d^2 z / dx^2`` by central differences along x (0 on the edge columns)."""
    out = np.zeros_like(z)
    if z.shape[1] >= 3:
        out[:, 1:-1] = (z[:, 2:] - 2.0 * z[:, 1:-1] + z[:, :-2]) / (dx * dx)
    return out


def _corners(valid: np.ndarray) -> np.ndarray:
    """Cells whose four diagonal neighbours hold data (the grid's edge counts as data)."""
    v = np.pad(valid, 1, constant_values=True)
    return v[2:, 2:] & v[2:, :-2] & v[:-2, 2:] & v[:-2, :-2]


def _facet_curvature(z: np.ndarray, d: float, axis: int) -> np.ndarray:
    """``tan(dtheta/2)/(ds/2)`` between the facets either side of each cell along ``axis`` (0 at the edges)."""
    a = np.moveaxis(z, axis, -1)
    out = np.zeros_like(a)
    if a.shape[-1] >= 3:
        dz = np.diff(a, axis=-1)
        alpha = np.arctan2(-dz, d)             # facet angle, positive where the bed falls towards +axis
        length = np.hypot(d, dz)
        dtheta = alpha[..., :-1] - alpha[..., 1:]
        dtheta = np.where(np.abs(dtheta) < 1e-12, 0.0, dtheta)   # round-off of a plane is not curvature
        out[..., 1:-1] = np.tan(0.5 * dtheta) / (0.25 * (length[..., :-1] + length[..., 1:]))
    return np.moveaxis(out, -1, axis)
