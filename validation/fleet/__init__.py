"""Fleet health (issue 20): many cars, many reflectors, many days.

The simulator's side (this package's first half; the joint estimator lives beside it in
``estimator.py``, ``model.py``, ``sequential.py``, ``attribution.py``):

- :mod:`.faults` -- the ``--fault`` grammar (car steps and drifts; reflector dirt, drift,
  misalignment, loss) and the per-day truth schedules it gives;
- :mod:`.weather` -- rain days and hours, the water film on the reflector plates (a
  transmission-line layer on metal with the Liebe–Hufford–Manabe permittivity of water), the
  wet radome;
- :mod:`.templates` -- the drive-by physics (:func:`validation.driveby.simulate.prepare`) run
  once per lane × speed on a short road: each pass's predicted level, its information
  Σ w and every fleet reflector's pass-mean loss factor;
- :mod:`.simulate` -- routes, the day task (all of a day's passes, vectorised, seeded by
  :func:`validation.compute.seeds.stream` ``(seed, day)``) and :func:`~.simulate.run_fleet`
  on a :mod:`validation.compute` engine with resume;
- :mod:`.store` -- the Zarr store the estimator reads (dimension ``pass``, one chunk per day)
  and :func:`~.store.open_fleet`.

Imports only forward: geometry, rcs_solver, validation.compute, validation.driveby,
validation.radar; ``store`` imports none of the simulator's modules.
"""
