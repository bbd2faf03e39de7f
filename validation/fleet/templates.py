"""The drive-by physics once per lane × speed: what one pass of one reflector gives.

A fleet of 10⁴ cars passes 10³ reflectors ~10⁸ times a month: far too many passes to drive
frame by frame. Every pass of a reflector from the same lane at the same speed sees the same
geometry (range, aspect, road bounce, atmosphere, SNR per m² at each frame), so
:func:`build` drives it once per (lane, speed) with :func:`validation.driveby.simulate.prepare`
on a short road (the scenario's own physics: solver patterns, two-ray F⁴, radar equation) and
keeps, for the pass of the road's middle reflector (a complete pass, frames ``used`` by the
extended model: predicted SNR ``snr_margin_db`` above the threshold, :mod:`validation.driveby.
health`):

- ``model_db`` = 10 log₁₀(Σ w g / Σ w): the pass's predicted level, g = σ_nominal F⁴ A / σ_ideal
  (what the radar knows: the nominal reflector at that aspect, the predicted multipath);
- the information Σ w (w = g²/Var n): the pass's statistic x̄ = Σ w (σ'/g) / Σ w is
  N(Q L, 1/Σ w) at the nominal level. Var n = (2 c SNR + 1)/(SNR₁ σ_ideal)² at level c = Q L W
  splits into ``var_a`` c + ``var_b`` (``var_a + var_b = 1/Σ w``): the simulation draws the
  noise at the pass's true level (weaker echoes are noisier in relative terms);
- ``headroom_db``: the median used frame's predicted SNR over the detection threshold. A pass
  whose level c (dB) falls below −headroom loses more than half of its frames: not detected
  (y = NaN). Above it the used frames are ≥ 10 dB over the threshold at c = 1 and are detected
  with probability ≈ 1 (the extended model's selection, no censoring bias);
- every fleet reflector's loss factor L = Σ w (σ_true/σ_nominal) / Σ w over that pass: its
  manufactured unit (a member of the scenario's pool of ``n_patterns`` solved reflectors) at
  its own installation pose (seeded per fleet reflector), and at each misaligned pose of a
  ``tilt=`` fault (the pattern solved again on a window around the new aspects when the pass
  leaves the solved one).

Lanes: every lane of the scenario's road (appendix A: 3); speeds: :data:`SPEEDS_KMH`.
The templates are computed in the client, in this process, before any day runs (~2 s per
lane), so that every engine gets the very same numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from geometry.errors import InputError

#: Speed classes (km/h) and the share of the fleet's cars in each (trucks, cars).
SPEEDS_KMH = (90.0, 130.0)
SPEED_SHARE = (0.25, 0.75)
#: Manufactured reflectors (solved patterns) of the fleet's pool.
N_POOL = 8


@dataclass
class Templates:
    """Per template t (lane-major: t = lane_index × n_speeds + speed_index) and reflector j."""

    lanes: list
    speeds_kmh: list
    model_db: np.ndarray  # (T,)
    var_a: np.ndarray  # (T,)
    var_b: np.ndarray  # (T,)
    headroom_db: np.ndarray  # (T,)
    frames_used: np.ndarray  # (T,)
    loss: np.ndarray  # (T, M): L of each reflector at its installed pose
    pattern_id: np.ndarray  # (M,)
    poses: np.ndarray  # (M, 3) rad
    tilted: dict = field(default_factory=dict)  # {(j, deg): (T,) L at the tilted pose}
    freq_hz: float = 77e9
    spacing_m: float = 66.243
    info: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return int(self.model_db.size)

    @property
    def sd_db(self) -> np.ndarray:
        """Std of y_db at the nominal level (delta method): 10/ln 10 · √(1/Σ w)."""
        return 10.0 / math.log(10.0) * np.sqrt(self.var_a + self.var_b)

    def base_db(self) -> np.ndarray:
        """Each reflector's own level (manufacturing and installation, dB), lane-averaged."""
        return 10.0 * np.log10(self.loss.mean(axis=0))

    def tilt_db(self, j: int, deg: float) -> float:
        """The mean loss (dB) of reflector j misaligned by ``deg`` against its installed pose."""
        return float(10.0 * np.log10(self.tilted[(j, round(deg, 12))].mean()
                                     / self.loss[:, j].mean()))

    def describe(self) -> list[dict]:
        out = []
        for t in range(self.n):
            out.append({"template": t, "lane": int(self.lanes[t // len(self.speeds_kmh)]),
                        "speed_kmh": float(self.speeds_kmh[t % len(self.speeds_kmh)]),
                        "model_db": float(self.model_db[t]), "sd_db": float(self.sd_db[t]),
                        "headroom_db": float(self.headroom_db[t]),
                        "frames_used": int(self.frames_used[t])})
        return out


def _pass_losses(sim, echoes, los, w, sig_nom, patterns, member, poses, rpw, method, m_list,
                 step, progress):
    """L = Σ w σ_true/σ_nominal / Σ w of each (member, pose) over one pass's frames."""
    from validation.driveby import road

    sc = echoes.scene
    pol = echoes.cfg["radar"]["polarization"]
    n_f = los.shape[0]
    n_r = poses.shape[0]
    rots = np.stack([sc.rotation_nominal @ road.pose_rotation(p) for p in poses])
    los_all = np.tile(los, (n_r, 1))
    rot_all = np.repeat(rots, n_f, axis=0)
    th, ph, av, ah = road.own_frame_angles(los_all, rot_all)
    a = av if pol == "V" else ah
    s = np.empty(th.size)
    who = np.repeat(member, n_f)
    for k in np.unique(who):
        sel = who == k
        pat = patterns[k]
        if not pat.covers(th[sel], ph[sel]):  # a misaligned pose outside the solved window
            from validation.driveby import reflectors

            tg, pg = reflectors.window_grid(th[sel].min() - 2 * step, th[sel].max() + 2 * step,
                                            ph[sel].min() - 2 * step, ph[sel].max() + 2 * step,
                                            step)
            pat = sim._pattern(m_list[k], sc.freq_hz, tg, pg, rpw, progress, method)
        s[sel] = np.abs(sim._co_polar(pat, th[sel], ph[sel], a[sel])) ** 2
    ratio = s.reshape(n_r, n_f) / sig_nom[None, :]
    return (ratio * w[None, :]).sum(axis=1) / w.sum()


def build(cfg, seed: int, n_reflectors: int, tilts: dict | None = None,
          speeds_kmh=SPEEDS_KMH, n_pool: int = N_POOL, progress=None) -> Templates:
    """The templates of a fleet of ``n_reflectors`` on scenario ``cfg`` (manufacturing pool and
    installation poses seeded by ``seed``); ``tilts``: {reflector: [total degrees]}."""
    from validation.compute import seeds
    from validation.driveby import health, reflectors, road
    from validation.driveby import simulate as sim

    refl_cfg = cfg["reflectors"]
    n_lanes = int(cfg["road"]["n_lanes"])
    spacing = float(refl_cfg["spacing"])
    length = max(1200.0, (n_pool + 3) * spacing)
    rng = seeds.stream(seed, 2**31 - 1, 1)  # the fleet's installation: its own stream
    poses = reflectors.draw_poses(rng, n_reflectors, refl_cfg)
    member = rng.integers(0, n_pool, n_reflectors)
    tilts = tilts or {}
    lanes = list(range(1, n_lanes + 1))
    T = n_lanes * len(speeds_kmh)
    model_db, var_a, var_b, head, used_n = (np.empty(T) for _ in range(5))
    loss = np.empty((T, n_reflectors))
    tilted = {(j, round(d, 12)): np.empty(T) for j, ds in tilts.items() for d in ds}
    info: dict = {}
    for li, lane in enumerate(lanes):
        for si, v_kmh in enumerate(speeds_kmh):
            t = li * len(speeds_kmh) + si
            c = cfg.with_overrides({("road", "length"): length, ("car", "lane"): lane,
                                    ("car", "speed"): v_kmh / 3.6,
                                    ("reflectors", "n_patterns"): n_pool,
                                    ("estimation", "calibration_patterns"): 1,
                                    ("radar", "health"): "constant", ("radar", "q"): 1.0})
            if progress:
                progress(f"pass template: lane {lane}, {v_kmh:g} km/h")
            e = sim.prepare(c, seed, measure_interpolation=False, manufacturing_seed=seed)
            sc = e.scene
            mid = sc.n_reflectors // 2
            est = c["estimation"]
            w_all, used_all = health.pass_weights(e.sigma_nominal, e.f4_predicted, e.atm,
                                                  e.snr1, e.sigma_ideal_m2, e.threshold, est)
            sel = (e.refl == mid) & used_all
            if not sel.any():
                raise InputError(f"{cfg.origin} [estimation].snr_margin_db", "a pass must have "
                                 f"frames above the margin (lane {lane}, {v_kmh:g} km/h)",
                                 est["snr_margin_db"])
            w = w_all[sel]
            g = (e.sigma_nominal * e.f4_predicted * e.atm)[sel] / e.sigma_ideal_m2
            snr_pred = est["q_nominal"] * (e.sigma_nominal * e.f4_predicted * e.atm
                                           * e.snr1)[sel]
            den = (e.snr1[sel] * e.sigma_ideal_m2) ** 2 * g**2
            sw = w.sum()
            model_db[t] = 10.0 * math.log10(float((w * g).sum() / sw))
            var_a[t] = float((w**2 * 2.0 * snr_pred / den).sum() / sw**2)
            var_b[t] = float((w**2 * 1.0 / den).sum() / sw**2)
            head[t] = 10.0 * math.log10(float(np.median(snr_pred)) / e.threshold)
            used_n[t] = int(sel.sum())
            los, _, _ = road.line_of_sight(sc, e.frame[sel], e.refl[sel])
            sig_nom = e.sigma_nominal[sel]
            step = float(e.info.get("pattern_step_deg", 0.5)) * math.pi / 180.0
            rpw = float(e.info["rays_per_wavelength"])
            method = e.info["method"]
            loss[t] = _pass_losses(sim, e, los, w, sig_nom, e.patterns, member, poses, rpw, method,
                                   e.manufactured, step, progress)
            for (j, deg) in tilted:
                p = poses[j].copy()
                p[0] += math.radians(deg)
                tilted[(j, deg)][t] = _pass_losses(sim, e, los, w, sig_nom, e.patterns,
                                                   member[j:j + 1], p[None, :], rpw, method,
                                                   e.manufactured, step, progress)[0]
            info = {"freq_hz": sc.freq_hz, "sigma_ideal_m2": e.sigma_ideal_m2,
                    "detection_threshold": e.threshold, "method": method,
                    "pattern_step_deg": e.info.get("pattern_step_deg"),
                    "rays_per_wavelength": rpw, "snr_margin_db": float(est["snr_margin_db"]),
                    "template_road_m": length}
    return Templates(lanes, list(speeds_kmh), model_db, var_a, var_b, head, used_n, loss,
                     member, poses, tilted, float(info.get("freq_hz", 77e9)), spacing, info)
