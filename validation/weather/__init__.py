"""Weather, dirt and finishes on the plates: their loss factors, tables and tolerance (issue 24 §6).

- :mod:`validation.weather.losses` — L = σ_coated/σ_bare of the nominal trihedral under a
  uniform layer (water film, ice, wet snow, dust, paints), solved by the beam engine; the
  scenario tables of ``cornercal weather``; a loss sample of a lognormal film-thickness
  distribution (:func:`~validation.weather.losses.film_loss_sample`, an ``EmpiricalLoss`` for
  the drive-by, the fleet and the estimators);
- :mod:`validation.weather.finishes` — the largest paint or powder thickness within a loss
  budget (``cornercal tolerance --defects coating``), exact and deterministic.
"""

from validation.weather.finishes import band_frequencies, finish_limit, finish_limits
from validation.weather.losses import (
    FilmLossSample,
    LossGrid,
    dust_table,
    film_loss_sample,
    finish_table,
    ice_table,
    loss_grid,
    nominal_mesh,
    snow_material,
    snow_table,
    solve_amplitudes,
    thickness_step_m,
    water_table,
)

__all__ = ["FilmLossSample", "LossGrid", "band_frequencies", "dust_table", "film_loss_sample",
           "finish_limit", "finish_limits", "finish_table", "ice_table", "loss_grid",
           "nominal_mesh", "snow_material", "snow_table", "solve_amplitudes",
           "thickness_step_m", "water_table"]
