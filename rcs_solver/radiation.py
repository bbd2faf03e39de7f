"""Physical-optics re-radiation of every ray-tube hit toward the radar (monostatic PO-SBR).

Physics (PEC, e^{+jωt}, free space, k = 2πf/c, η the free-space impedance):

* PO current on the lit side of a facet (Knott, Shaeffer & Tuley, *Radar Cross Section*, 2nd ed.,
  ch. 5, the physical-optics approximation; Balanis, *Advanced Engineering Electromagnetics*,
  2nd ed., ch. 7, physical equivalent):
  J = 2 n̂ × H_inc, with H_inc = (1/η) d̂ × E_inc for a ray travelling along d̂, so
  η J = 2 n̂ × (d̂ × E) = 2 [ d̂ (n̂·E) - E (n̂·d̂) ].
* Far field of a surface current (Balanis, ch. 6, the vector potential's far-zone field):
  E_s(r ŝ) = -jkη e^{-jkr}/(4πr) ∫ [J - (J·ŝ) ŝ] e^{+jk ŝ·x'} dS'.
* Scattering amplitude (CONVENTIONS.md): S_pq = √(4π) lim_{r→∞} r e^{jkr} p̂·E_s / E₀, so
  σ_pq = 4π r² |E_s,p|² / |E₀|² = |S_pq|². With receive vectors p̂ ∈ {θ̂, φ̂} ⟂ ŝ = r̂ the
  transverse projection drops out and
  S_pq = -j k/√(4π) · Σ_hits  P_pq · ∫_footprint e^{-jk(s(x') - r̂·x')} dS',
  P_pq = 2 [ (p̂·d̂)(n̂·ê_q) - (p̂·ê_q)(n̂·d̂) ]   (ê_q: tube field for transmit q, unit norm).
  Flat plate, normal incidence: P = 2, ∫ dS = A, so σ = 4π A²/λ² exactly (Knott et al. ch. 5).

Footprint integral (the SBR ray-tube integral of Ling, Chou & Lee, IEEE Trans. AP-37(2), 1989,
done exactly over the tube's parallelogram footprint instead of at its centre only): a tube of
cross-section edges a₁ = du u₁, a₂ = dv u₂ (⟂ d̂) hits the facet in the parallelogram spanned by
b_i = a_i - d̂ (n̂·a_i)/(n̂·d̂), of area du·dv/|n̂·d̂|. Across it the incident phase is
e^{-jk d̂·(x'-x)} and the radiation phase e^{+jk r̂·(x'-x)}, so with w = r̂ - d̂

  ∫ = (du dv / |n̂·d̂|) · sinc(k w·b₁/2) · sinc(k w·b₂/2) · e^{-jk (s - r̂·x)},   sinc(z) = sin z / z,

exact for a linear phase across a parallelogram. In the specular direction (w ∥ n̂) both sincs
are 1 and the sum over tubes reduces to the geometric-optics aperture integral.

Precision and cost: for up to :data:`FREQ_CHUNK` frequencies the radiation fuses into the
tracer's kernel; longer sweeps evaluate the frequency-independent per-hit factors once and then
compute per frequency only the sincs and the phase k·L, the latter in float64 and reduced modulo
2π before the float32 sin/cos. L = s - R_off - r̂·x_scene is a short, target-sized length; the
remaining per-direction phase e^{2jk r̂·c} (reference at the reflector-frame origin) and the constant
-jk/√(4π) are applied on the host in float64 (:func:`finish`). Sums accumulate in float64.
"""

from __future__ import annotations

import importlib
import math

import numpy as np

from rcs_solver import ray_layers
from rcs_solver.tracer import Hits

#: Accumulator layout per (direction, frequency): order bucket (4) × channel (4) × re/im (2).
N_BUCKETS = 4
N_CHANNELS = 4  # (rx, tx) = VV, VH, HV, HH, i.e. index 2*rx + tx with V=0, H=1
SLOT = N_BUCKETS * N_CHANNELS * 2
#: Frequencies handled per compiled kernel (bounds kernel size for long sweeps).
FREQ_CHUNK = 4
#: Largest per-thread buffer copies for ReduceMode.Expand on the CPU (bytes, all threads).
EXPAND_MAX_BYTES = 256 * 2**20
#: Floor on |n̂·d̂|: keeps grazing tubes' footprint finite (their sincs make them negligible).
MIN_COS = 1e-6


def order_bucket(order: int) -> int:
    """Bucket index of a bounce order: 1, 2, 3 -> 0, 1, 2; 4 and more -> 3."""
    return min(order, N_BUCKETS) - 1


#: Below this |z| the sinc product takes z = ±SINC_TINY: float32 sin(z) = z exactly there, so
#: sin z / z = 1 to the last bit, and the product of two such z stays a normal float32.
SINC_TINY = 1e-15


def _sinc_product(z1, z2):
    """sinc(z1)·sinc(z2) = sin z1 sin z2 / (z1 z2) with one division (float32)."""
    import drjit as dr

    z1 = dr.select(dr.abs(z1) < SINC_TINY, SINC_TINY, z1)
    z2 = dr.select(dr.abs(z2) < SINC_TINY, SINC_TINY, z2)
    return dr.sin(z1) * dr.sin(z2) / (z1 * z2)


class Accumulator:
    """Float64 device buffer of PO sums for one batch, ``n_dirs × n_freq × SLOT``."""

    def __init__(self, n_dirs: int, k_rad_per_m: np.ndarray, cuda: bool):
        import drjit as dr
        import mitsuba as mi

        self.n_dirs = int(n_dirs)
        self.k = np.asarray(k_rad_per_m, dtype=np.float64)
        self.n_freq = int(len(self.k))
        # The buffer's size becomes a literal of the compiled kernels (ReduceMode.Expand): round
        # the direction count up to a power of two so that batches of any size reuse a handful
        # of kernels (in memory and in Dr.Jit's on-disk cache) instead of compiling new ones.
        self.n_dirs_alloc = 1 << max(0, self.n_dirs - 1).bit_length()
        self.buffer = dr.zeros(mi.Float64, self.n_dirs_alloc * self.n_freq * SLOT)
        # Every ray of a direction adds into the same 32 slots: on the CPU, give each thread
        # its own copy of the (small) buffer instead of contending on atomics (ReduceMode.Expand,
        # about 20 % faster on the reference benchmark), unless the copies would be large.
        copies_bytes = 8 * self.n_dirs_alloc * self.n_freq * SLOT * max(1, dr.thread_count())
        if cuda:
            self.mode = dr.ReduceMode.Local
        elif copies_bytes <= EXPAND_MAX_BYTES:
            self.mode = dr.ReduceMode.Expand
        else:
            self.mode = dr.ReduceMode.Auto
        # LLVM: Dr.Jit's packet scatter (an 8-wide ArrayXf64 per hit; 30-40 % less time for the
        # accumulation in a micro-benchmark, the same sums bit for bit). CUDA keeps one scatter
        # per sum (not measured on a GPU here).
        self.packets = not cuda
        self.packet_type = (importlib.import_module(mi.Float64.__module__).ArrayXf64
                            if self.packets else None)
        self.k_dev = [dr.opaque(mi.Float64, float(k)) for k in self.k]
        self.f_dev = [dr.opaque(mi.UInt32, f) for f in range(self.n_freq)]

    def add_hits(self, hits: Hits, launch_offset_m) -> None:
        """PO radiation of ``hits`` toward the radar, summed per direction and frequency.

        Up to :data:`FREQ_CHUNK` frequencies the scatters are only queued, so that they fuse
        into the tracer's kernel for this bounce; longer sweeps first evaluate the per-hit,
        frequency-independent factors and then run one kernel per chunk of frequencies.
        """
        import drjit as dr
        import mitsuba as mi

        j, visible = hits.dir_index, hits.visible
        x, d, n, u1, u2 = hits.x_m, hits.d, hits.n, hits.u1, hits.u2
        values = hits.dir_values
        r_hat, th, ph = values.r_hat, values.theta_hat, values.phi_hat
        du, dv = values.du_m, values.dv_m

        nd = dr.dot(n, d)  # < 0 on the lit side
        # (dr.select, not dr.minimum: LLVM's float minimum intrinsic fails on some CPUs)
        nd = dr.select(nd < -MIN_COS, nd, -MIN_COS)
        inv_nd = 1.0 / nd
        area = -(du * dv) * inv_nd
        w = r_hat - d
        wd_nd = dr.dot(w, d) * inv_nd
        # w·b_i with b_i = a_i - d (n·a_i)/(n·d), a_1 = du u1, a_2 = dv u2
        alpha1 = 0.5 * du * (dr.dot(w, u1) - wd_nd * dr.dot(n, u1))
        alpha2 = 0.5 * dv * (dr.dot(w, u2) - wd_nd * dr.dot(n, u2))
        length = hits.path_m - mi.Float64(launch_offset_m) - mi.Float64(dr.dot(r_hat, x))
        # Field after (order-1) reflections: (-1)^(order-1) u_q (tracer docstring).
        sign = dr.opaque(mi.Float, -1.0 if hits.order % 2 == 0 else 1.0)
        bucket = dr.opaque(mi.UInt32, order_bucket(hits.order))
        if hits.material is None:
            pols = []
            for p in (th, ph):  # receive V, H
                pd = dr.dot(p, d)
                for u in (u1, u2):  # transmit V, H
                    pols.append(2.0 * sign * (pd * dr.dot(n, u) - dr.dot(p, u) * nd))
        else:  # a coated solve (one frequency): complex factors (re, im) of the currents with Γ
            if self.n_freq != 1:
                raise ValueError("a coated solve accumulates one frequency per trace")
            m, gte, gtm = hits.material
            pols = [pq for row in ray_layers.polarization_factors(
                m, gte, gtm, d, n, u1, u2, sign, r_hat, (th, ph)) for pq in row]
        lazy = self.n_freq <= FREQ_CHUNK
        if not lazy:
            dr.eval(j, area, alpha1, alpha2, length, pols, visible)

        base_j = j * mi.UInt32(self.n_freq)
        two_pi = 2.0 * math.pi
        for f0 in range(0, self.n_freq, FREQ_CHUNK):
            for f in range(f0, min(self.n_freq, f0 + FREQ_CHUNK)):
                k64 = self.k_dev[f]
                k32 = mi.Float(k64)
                amp = area * _sinc_product(k32 * alpha1, k32 * alpha2)
                phase = k64 * length
                phase = phase - two_pi * dr.round(phase * (1.0 / two_pi))
                s, c = dr.sincos(mi.Float(phase))
                re = amp * c
                im = -amp * s
                # float32 products (inputs are float32), float64 sums
                terms = []
                for pol in pols:
                    if isinstance(pol, tuple):  # complex (coated): (re + j im)(P_r + j P_i)
                        terms += [mi.Float64(re * pol[0] - im * pol[1]),
                                  mi.Float64(re * pol[1] + im * pol[0])]
                    else:
                        terms += [mi.Float64(re * pol), mi.Float64(im * pol)]
                if self.packets:
                    # the 8 sums of one (direction, frequency, bucket) are consecutive: one
                    # packet scatter of 8 float64 (index in units of 8) instead of 8 scatters
                    block = (base_j + self.f_dev[f]) * N_BUCKETS + bucket
                    dr.scatter_reduce(dr.ReduceOp.Add, self.buffer, self.packet_type(*terms),
                                      block, active=visible, mode=self.mode)
                else:
                    base = ((base_j + self.f_dev[f]) * SLOT + bucket * (N_CHANNELS * 2))
                    for slot, term in enumerate(terms):
                        dr.scatter_reduce(dr.ReduceOp.Add, self.buffer, term, base + slot,
                                          active=visible, mode=self.mode)
            if not lazy:
                dr.eval(self.buffer)

    def to_numpy(self) -> np.ndarray:
        """Complex sums shaped (n_dirs, n_freq, bucket, rx, tx)."""
        a = np.asarray(self.buffer, dtype=np.float64).reshape(
            self.n_dirs_alloc, self.n_freq, N_BUCKETS, 2, 2, 2)[:self.n_dirs]
        return a[..., 0] + 1j * a[..., 1]


def finish(sums: np.ndarray, k_rad_per_m: np.ndarray, r_hat: np.ndarray,
           center_m: np.ndarray) -> np.ndarray:
    """Scattering amplitudes S (m) from the raw sums: × -jk/√(4π) · e^{2jk r̂·c} (float64).

    ``sums``: (n_dirs, n_freq, ...) complex; ``r_hat``: (n_dirs, 3); ``center_m``: the scene
    centre c in the reflector frame. The factor e^{2jk r̂·c} moves the phase reference from the
    scene centre to the reflector-frame origin (the two-way path difference 2 r̂·c).
    """
    k = np.asarray(k_rad_per_m, dtype=np.float64)
    rc = r_hat @ np.asarray(center_m, dtype=np.float64)  # (n_dirs,)
    factor = (-1j * k[None, :] / math.sqrt(4.0 * math.pi)) * np.exp(2j * np.outer(rc, k))
    extra = (1,) * (sums.ndim - 2)
    return sums * factor.reshape(factor.shape + extra)
