"""Which spherical-harmonic shapes the liquid's added mass covers: the rules, without DOLFINx (the cost
estimate uses them before any mesh exists; workbench.fem.liquid_shapes builds the terms)."""

from __future__ import annotations

import math

#: The automatic degree stops before the terms (one per harmonic) outnumber this: each costs a solve after every
#: factorisation and two dense columns of the DOF count (degree 16 on a full shell, 47 on an octant).
MAX_AUTOMATIC_TERMS = 300


def sector_harmonics(sector: str, max_degree: int) -> list[tuple[int, int]]:
    """The (n, m), 1 <= n <= max_degree, whose shapes the sector holds: all on the full shell, the even ones
    (n, m even, m >= 0) on the octant."""
    if sector == "full":
        return [(n, m) for n in range(1, max_degree + 1) for m in range(-n, n + 1)]
    if sector == "octant":
        return [(n, m) for n in range(2, max_degree + 1, 2) for m in range(0, n + 1, 2)]
    raise ValueError(f"the liquid's shape added mass needs a closed shell (octant or full), not {sector!r}")


def automatic_max_degree(outer_ratio: float, mesh_size: float, sector: str) -> int:
    """Every degree a mesh of element size ``mesh_size`` (units R_I) resolves on the outer face, pi R_O / h (two
    P2 elements a wavelength), lowered until the sector's terms number at most MAX_AUTOMATIC_TERMS. A degree left
    out would move as in vacuum, and in a liquid the high degrees are the fast-growing ones."""
    degree = max(1, int(math.pi * outer_ratio / mesh_size))
    while degree > 1 and len(sector_harmonics(sector, degree)) > MAX_AUTOMATIC_TERMS:
        degree -= 1
    return degree
