"""Monte Carlo campaigns of imperfect, imperfectly installed trihedrals (the seed's chapter 3).

- :mod:`.losses` — the loss factors, what each one perturbs, and how they are solved;
- :mod:`.realizations` — the campaign's parameters, random draws (one stream per realization)
  and the solve of one chunk;
- :mod:`.store` — the resumable netCDF file or Zarr store (argument fingerprint, chunks, atomic
  writes; on :mod:`validation.compute.store`);
- :mod:`.tasks` — the worker task of one chunk;
- :mod:`.campaign` — :func:`~.campaign.run_campaign` on the current engine
  (:mod:`validation.compute`), and every name of :mod:`.realizations`;
- :mod:`.tolerance`, :mod:`.defect_limits`, :mod:`.defect_tolerance` — the tolerance tables;
- :mod:`.fits` — beta (maximum likelihood on [0, 1]) and normal fits;
- :mod:`.analytic` — the thesis's pdfs (3.27, 3.47, 3.57, 3.65), beta approximations, KL
  divergences and the product-of-betas approximation;
- :mod:`.criteria` — the second-peak criterion (Table 3.1) and its 6σ check (Table 3.2).
"""

#: Realizations per chunk of a campaign (one atomic write each) unless told otherwise. Kept
#: here, not in :mod:`.campaign`, so that ``cornercal --help`` reads it without numpy.
DEFAULT_CHUNK = 512
