"""Taylor factors N (3.18) and K (3.45): exact values vs the thesis, and vs finite differences of
the exact GO RCS (polygon clipping, independent of eq. 2.10)."""

from __future__ import annotations

import xarray as xr

from validation.checks import SuiteResult, check_close, suite
from validation.laws import ruck, taylor


@suite("taylor", "Taylor factors N and K of the boresight loss (3.18, 3.45)")
def run(profile: str) -> SuiteResult:
    t0, p0 = taylor.BORESIGHT_THETA_RAD, taylor.BORESIGHT_PHI_RAD
    n, k = taylor.n_factor(), taylor.k_factor()
    n_fd = taylor.second_difference_half_curvature(
        lambda th: ruck.go_effective_area(0.1, th, p0) ** 2, t0, 1e-2)
    k_fd = taylor.second_difference_half_curvature(
        lambda ph: ruck.go_effective_area(0.1, t0, ph) ** 2, p0, 1e-2)
    fd_src = "GO area(T ∩ −T) by polygon clipping, Richardson central differences (h = 0.01 rad)"
    fd_note = ("the curvature of the exact GO RCS by an algorithm that does not use eq. (2.10): "
               "Richardson-extrapolated differences are accurate to ~1e-9 at h = 0.01 rad")
    checks = [
        check_close("N (3.18): curvature of the exact GO RCS in θ vs the closed form 5", n_fd,
                    n, 1e-8, unit="1/rad²", source=fd_src, note=fd_note),
        check_close("K (3.45): curvature of the exact GO RCS in φ vs the closed form 10/3", k_fd,
                    k, 1e-8, unit="1/rad²", source=fd_src, note=fd_note),
        check_close("N: cornercal vs the thesis's printed value 5.0", n, taylor.N_THESIS, 0.05,
                    unit="1/rad²", source="thesis sec. 3.1.2",
                    note="printed to one decimal: ±0.05"),
        check_close("K: cornercal vs the thesis's printed value 3.33", k, taylor.K_THESIS, 0.005,
                    unit="1/rad²", source="thesis sec. 3.2.1",
                    note=f"printed to two decimals: ±0.005 (eq. (3.45) with the thesis's "
                         f"θ₀ = 54.7° gives {taylor.k_factor_thesis_form():.6f})"),
    ]
    ds = xr.Dataset({
        "value": (("factor", "source"), [[n, n_fd, taylor.N_THESIS],
                                         [k, k_fd, taylor.K_THESIS]], {"units": "1/rad^2"}),
    }, coords={"factor": ["N", "K"], "source": ["closed form", "finite differences GO",
                                                "thesis"]})
    ds.attrs.update(figure_kind="table",
                    caption="Taylor curvature factors N (eq. 3.18) and K (eq. 3.45) of the GO "
                            "loss near boresight, in 1/rad²: read that the closed form, finite "
                            "differences of the GO law and the thesis's printed values agree "
                            "to the printed digits")
    return SuiteResult(checks, {"taylor_factors": ds})
