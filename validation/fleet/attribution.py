"""Attribution of an alarm to the car or the reflector, with the evidence of the alarm's day.

From the day's passes and the joint fit (q̂, r̂, ŵ of :func:`model.fit_passes`):

- **car i alarmed**: for each distinct reflector j it passed that day, the car's own reading of
  its health there, ĥ_ij = mean_k v_k (z_k − r̂_j^(−i) − ŵ_b) [dB], with r̂_j^(−i) the reflector's
  condition from the *other* cars' passes alone (leave-one-car-out weighted mean of
  z − q̂ − ŵ). The reflector "reads low for this car" when ĥ_ij < q_a/2 (q_a the car threshold,
  10 log10(q_alarm/q_nominal)) halved — nearer the alarm level than healthy, the CUSUM's
  reference value — and "fine for other cars" when r̂_j^(−i) ≥ reflector_alarm_db.
  Cause "car" when more than half of its distinct reflectors (and at least 2) are low for it
  and fine for the others; "reflector" when most of its low readings come from reflectors that
  read low for the other cars too; else "undetermined".
- **reflector j alarmed**: for each distinct car i that passed it, that car's reading of the
  reflector, ĉ_ij = mean v (z − q̂_i − ŵ_b). "Low" when ĉ_ij < (reflector_alarm_db + μ_r)/2,
  nearer the threshold than the clean level. Cause
  "reflector" when more than half of its distinct cars (and at least 2) saw it low; "car" when
  the low readings come mostly from cars that are themselves alarmed; else "undetermined".

A rain hour lowers every pass of the hour alike and is absorbed by ŵ(b): it adds to neither
count. All quantities in dB.
"""

from __future__ import annotations

import numpy as np

__all__ = ["attribute_car", "attribute_reflector"]


def _pairs(key, v, x):
    ids, inv = np.unique(key, return_inverse=True)
    sv = np.bincount(inv, v)
    return ids, np.bincount(inv, v * x) / sv, sv


def attribute_car(fit, i: int, q_alarm_db: float, reflector_alarm_db: float,
                  test: str) -> dict:
    """The evidence for car i's alarm from the fit's passes (see the module docstring)."""
    P = fit.passes
    car, refl, b, z, v = P["car"], P["refl"], P["b"], P["z"], P["v"]
    mine = car == i
    n_r = int(np.unique(refl[mine]).size)
    if n_r == 0:
        return _record("car", i, test, "undetermined",
                       {"n_reflectors": 0, "n_low_here_fine_elsewhere": 0,
                        "n_low_also_for_others": 0})
    # other cars' view of each reflector
    others = ~mine
    M = int(fit.r.size)
    so = np.bincount(refl[others], v[others] * (z[others] - fit.q[car[others]] - fit.w[b[others]]),
                     M)
    wo = np.bincount(refl[others], v[others], M)
    with np.errstate(invalid="ignore", divide="ignore"):
        r_loo = np.where(wo > 0, so / wo, np.nan)
    ids, h, _ = _pairs(refl[mine], v[mine], z[mine] - np.nan_to_num(r_loo[refl[mine]])
                       - fit.w[b[mine]])
    fine_elsewhere = np.isfinite(r_loo[ids]) & (r_loo[ids] >= reflector_alarm_db)
    low = h < q_alarm_db / 2  # closer to the alarm level than to healthy (the CUSUM's midpoint)
    n_low_fine = int(np.sum(low & fine_elsewhere))
    n_low_other = int(np.sum(low & ~fine_elsewhere & np.isfinite(r_loo[ids])))
    if n_r >= 2 and n_low_fine > n_r / 2:
        cause = "car"
    elif n_low_other > n_low_fine:
        cause = "reflector"
    else:
        cause = "undetermined"
    return _record("car", i, test, cause,
                   {"n_reflectors": n_r, "n_low_here_fine_elsewhere": n_low_fine,
                    "n_low_also_for_others": n_low_other,
                    "q_hat_day_db": float(fit.m_q[i]) if np.isfinite(fit.m_q[i]) else None})


def attribute_reflector(fit, j: int, reflector_alarm_db: float, alarmed_cars, test: str,
                        clean_db: float = -0.5) -> dict:
    """The evidence for reflector j's alarm from the fit's passes."""
    P = fit.passes
    car, refl, b, z, v = P["car"], P["refl"], P["b"], P["z"], P["v"]
    mine = refl == j
    ids, c, _ = _pairs(car[mine], v[mine], z[mine] - fit.q[car[mine]] - fit.w[b[mine]])
    n_c = int(ids.size)
    low = c < (reflector_alarm_db + clean_db) / 2  # nearer the threshold than clean
    alarmed = np.isin(ids, np.asarray(list(alarmed_cars), dtype=np.int64))
    n_low = int(low.sum())
    n_low_alarmed = int(np.sum(low & alarmed))
    if n_c >= 2 and n_low > n_c / 2:
        cause = "reflector"
    elif n_low and n_low_alarmed > n_low / 2:
        cause = "car"
    else:
        cause = "undetermined"
    return _record("reflector", j, test, cause,
                   {"n_cars": n_c, "n_cars_low": n_low, "n_low_from_alarmed_cars": n_low_alarmed,
                    "loss_day_db": float(fit.m_r[j]) if np.isfinite(fit.m_r[j]) else None})


def _record(unit, uid, test, cause, evidence):
    return {"unit": unit, "id": int(uid), "test": test, "cause": cause, "evidence": evidence}
