"""Material parameters shared by the forms, the scene and the references (no UFL here)."""


def beta_from_poisson(nu: float) -> float:
    """Blatz's exponent beta = nu / (1 - 2 nu), dimensionless; the small-strain Lame lambda is 2 beta mu."""
    if not -1.0 < nu < 0.5:
        raise ValueError(f"Poisson ratio nu must lie in (-1, 0.5), got {nu}")
    return nu / (1.0 - 2.0 * nu)
