"""Drive-by: the whole calibration scheme simulated on a road (see docs/driveby.md).

One job per module, in the order the numbers flow:

- :mod:`.quantities`, :mod:`.config` -- the TOML scenario (units, defaults, the ``appendix-a``
  preset in ``presets/``), validated into SI;
- :mod:`.road` -- lanes, reflector positions and nominal pose, the car's frames, what is in
  view, the line of sight in each reflector's own frame;
- :mod:`.reflectors` -- manufacturing (ISO 2768-1) and installation draws, the auto ray density
  (spacing ∝ leg), solver patterns over the drive's angular window, their interpolation and its
  error;
- :mod:`.propagation` -- free space or two rays over asphalt (Fresnel V/H, roughness, four-path
  F⁴), atmospheric attenuation;
- :mod:`.measurement` -- radar-equation SNR, complex Gaussian noise, detection, σ_measured;
- :mod:`.simulate` -- the drive, vectorised over (frame, reflector), as an xarray Dataset
  (stacked in memory); the loss model's own manufactured population and its draws of p(L); the
  pattern solves as tasks on the campaign engine;
- :mod:`.store` -- the drive file: frame × reflector variables, chunked and zlib-compressed,
  written and read back block by block of frames;
- :mod:`.health` -- Q from a drive: multi-target MLE (eq. 4.29), its interval with the loss
  model's uncertainty, and CUSUM under the thesis's and the extended measurement model;
- :mod:`.deploy` -- the deployment designer (leg × spacing × tolerance class), in-process or its
  designs as tasks on the campaign engine.

Imports: geometry (frame, highway, targets), rcs_solver (``solve``, ``dataset``), validation.radar,
validation.estimators, validation.montecarlo (the campaign engine and its worker set-up) — never
reports.
"""
