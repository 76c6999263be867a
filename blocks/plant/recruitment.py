"""The FES recruitment curve of the Hammerstein muscle model (paper eq. 6, 12, Table 2).

    f(u) = β1·|u − u_knot|³ + β2 + β3·u + β4·u² + β5·u³      u = pulse width [µs]

The identified spline has f(0) ≈ 0.052 (an offset of the fit, not a torque), so the model
recruits nothing below a threshold pulse width: f(u) = 0 for u < u_th. Above the identified
range the curve is held: f(u) = f(u_sat) for u > u_sat. Shared by `fes_muscle` and `ilc_newton`.
"""
import numpy as np
from pipeline.block import ParamError, compiled_helper

#: Table 2: β1 … β5 of eq. 12 (the knot of the |·|³ term is at 150 µs)
TABLE2_BETA = (2.41e-8, -0.0294, 0.0023, -6.98e-6, 1.56e-8)
TABLE2_KNOT = 150.0


@compiled_helper(inline=False, cache=True)     # also called from Python, by check_recruitment
def spline(beta, knot, u):
    """The cubic spline of eq. 12 itself, without threshold or saturation."""
    d = u - knot
    return beta[0] * abs(d) ** 3 + beta[1] + beta[2] * u + beta[3] * u * u + beta[4] * u * u * u


@compiled_helper(inline=False, cache=True)     # also called from Python, by check_recruitment
def spline_slope(beta, knot, u):
    """df/du of the spline: 3β1·|u − knot|·(u − knot) + β3 + 2β4·u + 3β5·u²."""
    d = u - knot
    return 3.0 * beta[0] * abs(d) * d + beta[2] + 2.0 * beta[3] * u + 3.0 * beta[4] * u * u


@compiled_helper(inline=False)
def recruitment(beta, knot, threshold, saturation, u):
    """f(u): 0 below the threshold, the spline up to the saturation, held above it."""
    if u < threshold:
        return 0.0
    if u > saturation:
        u = saturation
    return spline(beta, knot, u)


@compiled_helper(inline=False)
def newton_slope(beta, knot, threshold, saturation, u):
    """The slope a Newton step uses at u (ilc_newton): f'(u) where f is smooth; below the
    threshold, where f' = 0 would make the Jacobian singular, the secant from (u, 0) to the
    threshold point (u_th, f(u_th)), so a step asking for the threshold activation lands on the
    threshold; above the saturation the slope just below it (the limits then hold u)."""
    if u < threshold:
        f_th = spline(beta, knot, threshold)
        return f_th / (threshold - u)
    if u > saturation:
        u = saturation
    return spline_slope(beta, knot, u)


def check_recruitment(beta, threshold, saturation, knot) -> None:
    """Refuse a curve that is not increasing or not positive on [threshold, saturation]."""
    if len(beta) != 5:
        raise ParamError("beta", f"expected the 5 coefficients β1 … β5 of eq. 12, got {len(beta)}",
                         "5 numbers [β1, β2, β3, β4, β5]")
    if not threshold < saturation:
        raise ParamError("threshold", f"the threshold {threshold:g} µs is not below the saturation "
                         f"{saturation:g} µs", f"threshold < saturation = {saturation:g} µs")
    beta = np.asarray(beta, dtype=np.float64)
    grid = np.linspace(threshold, saturation, 701)
    values = np.array([spline(beta, knot, u) for u in grid])
    slopes = np.array([spline_slope(beta, knot, u) for u in grid])
    if values.min() < 0.0:
        u = grid[int(np.argmin(values))]
        raise ParamError("beta", f"the recruitment curve is negative at {u:.4g} µs (f = {values.min():.4g}): "
                         "a stimulated muscle cannot push", "f(u) ≥ 0 on [threshold, saturation]")
    if slopes.min() <= 0.0:
        u = grid[int(np.argmin(slopes))]
        raise ParamError("beta", f"the recruitment curve is not increasing at {u:.4g} µs "
                         f"(f' = {slopes.min():.4g}): more stimulation must recruit more",
                         "f'(u) > 0 on [threshold, saturation]")
