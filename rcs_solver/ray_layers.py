"""Layer stacks in the ray engine (issue 24): Γ lookup, the carried field's update, the PO factor.

On bare metal the tracer carries two real unit vectors u₁, u₂ that are at once the tube's edges
and, up to the sign (−1)^(m−1), the fields of transmit V and H (:mod:`rcs_solver.tracer`). A
coated hit reflects TE and TM by different complex Γ (:mod:`rcs_solver.layers`), so the field
leaves that real plane. The tracer then also carries, per ray and for one frequency, a complex
2 × 2 matrix M with

    E_q = (−1)^(m−1) Σ_k M_kq u_k         (q = transmit V, H; M = I at launch),

u_k still reflecting as on metal (they stay the tube's edges). At a hit, with ŝ = (d̂ × n̂)/|·|,
p̂_i = d̂ × ŝ, a_k = u_k·ŝ and b_k = u_k·p̂_i (an orthonormal change of basis, so
a aᵀ + b bᵀ = I), the mirrored edges u'_k = H u_k and the reflection
E_r = Γ_TE (E·ŝ) ŝ + Γ_TM (E·p̂_i) p̂_r give (H ŝ = ŝ, H p̂_r = −p̂_i)

    M' = (Γ_TM b bᵀ − Γ_TE a aᵀ) M,

which is M on metal (Γ_TE = −1, Γ_TM = +1). The hit radiates the PO factor of
:mod:`rcs_solver.layered_po` (currents of the total field with the stack's Γ), the same physics
as the beam engine, here as Dr.Jit expressions fused into the tracer's kernels.

Γ comes from a table per stack for the one frequency traced (:func:`rcs_solver.layers.
gamma_table`, uniform in cos θ, linear interpolation: one gather pair per hit); stack 0 is bare
metal, exactly (−1, +1). Complex numbers are pairs (re, im) of float32 Dr.Jit arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rcs_solver.layers import TABLE_SAMPLES, gamma_table

#: |d̂ × n̂|² below which a hit is taken as normal incidence (ŝ := u₁, any ŝ ⟂ d̂ will do).
NORMAL_SIN2 = 1e-12


@dataclass
class RayMaterial:
    """What the tracer needs to reflect on layer stacks at one frequency: ``face_stack`` (UInt32
    per triangle, 0 = bare metal) and ``table`` (Float, (stacks + 1) × samples × 4: Re/Im Γ_TE,
    Re/Im Γ_TM against cos θ), ``samples`` the table's nodes."""

    face_stack: object
    table: object
    samples: int

    @staticmethod
    def build(face_stack: np.ndarray, resolved_stacks, freq_hz: float,
              samples: int = TABLE_SAMPLES) -> RayMaterial:
        """Tables of ``resolved_stacks`` (:meth:`geometry.coating.Coating.resolved` at
        ``freq_hz``) for the mesh's ``face_stack`` (its kept triangles)."""
        import drjit as dr
        import mitsuba as mi

        metal = np.tile(np.array([-1.0, 0.0, 1.0, 0.0]), (samples, 1))
        tables = [metal] + [gamma_table(layers, freq_hz, half, samples)
                            for layers, half in resolved_stacks]
        table = mi.Float(np.concatenate(tables).astype(np.float32).ravel())
        stack = mi.UInt32(np.asarray(face_stack, dtype=np.uint32))
        dr.eval(table, stack)
        return RayMaterial(stack, table, int(samples))


def cmul(a, b):
    """(a_r + j a_i)(b_r + j b_i) as a pair."""
    return a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0]


def lookup(material: RayMaterial, prim, cos):
    """Γ_TE, Γ_TM (pairs) of the hits on triangles ``prim`` lit at ``cos`` = |n̂·d̂|."""
    import drjit as dr
    import mitsuba as mi

    n = material.samples
    stack = dr.gather(mi.UInt32, material.face_stack, prim)
    # (dr.select, not dr.clip/dr.minimum: LLVM's float minimum intrinsic fails on some CPUs)
    x = dr.select(cos > 0.0, dr.select(cos < 1.0, cos, 1.0), 0.0) * (n - 1)
    fl = dr.floor(x)
    i = mi.UInt32(dr.select(fl < n - 2, fl, n - 2))
    w = x - mi.Float(i)
    base = (stack * n + i) * 4
    vals = []
    for c in range(4):
        lo = dr.gather(mi.Float, material.table, base + c)
        hi = dr.gather(mi.Float, material.table, base + 4 + c)
        vals.append(lo + w * (hi - lo))
    return (vals[0], vals[1]), (vals[2], vals[3]), stack


def incidence_frame(d, n, u1):
    """ŝ, p̂_i, p̂_r, d̂_r of hits along ``d`` on normals ``n`` (either side)."""
    import drjit as dr

    s = dr.cross(d, n)
    s2 = dr.squared_norm(s)
    s = dr.select(s2 > NORMAL_SIN2, s * dr.rsqrt(dr.select(s2 > NORMAL_SIN2, s2, 1.0)), u1)
    d_r = d - 2.0 * dr.dot(n, d) * n
    return s, dr.cross(d, s), dr.cross(d_r, s), d_r


def identity():
    """M = I as 8 Floats: columns q = V, H of (M_1q, M_2q), each (re, im)."""
    import mitsuba as mi

    one, zero = mi.Float(1.0), mi.Float(0.0)
    return (one, zero, zero, zero, zero, zero, one, zero)


def columns(m):
    """M's 8 Floats as two columns [(M_1q, M_2q)] of pairs."""
    return [((m[0], m[1]), (m[2], m[3])), ((m[4], m[5]), (m[6], m[7]))]


def update(m, gte, gtm, d, n, u1, u2):
    """M' = (Γ_TM b bᵀ − Γ_TE a aᵀ) M at a hit (module docstring); 8 Floats."""
    import drjit as dr

    s, p_i, _, _ = incidence_frame(d, n, u1)
    a = (dr.dot(u1, s), dr.dot(u2, s))
    b = (dr.dot(u1, p_i), dr.dot(u2, p_i))
    out = []
    for c1, c2 in columns(m):
        am = (a[0] * c1[0] + a[1] * c2[0], a[0] * c1[1] + a[1] * c2[1])  # a·M_q
        bm = (b[0] * c1[0] + b[1] * c2[0], b[0] * c1[1] + b[1] * c2[1])  # b·M_q
        te = cmul(gte, am)
        tm = cmul(gtm, bm)
        for k in range(2):
            out += [tm[0] * b[k] - te[0] * a[k], tm[1] * b[k] - te[1] * a[k]]
    return tuple(out)


def polarization_factors(m, gte, gtm, d, n, u1, u2, sign, r_hat, receive):
    """P[rx][tx] as pairs (re, im): the coated PO factor of :mod:`rcs_solver.layered_po` for
    the field E_q = sign·(M_1q u₁ + M_2q u₂); ``n`` on the lit side, ``receive`` (θ̂, φ̂)."""
    import drjit as dr

    s, p_i, p_r, d_r = incidence_frame(d, n, u1)
    rad = []
    for c1, c2 in columns(m):
        e = [sign * (c1[c] * u1 + c2[c] * u2) for c in range(2)]      # re, im vectors
        es = (dr.dot(e[0], s), dr.dot(e[1], s))
        ep = (dr.dot(e[0], p_i), dr.dot(e[1], p_i))
        te, tm = cmul(gte, es), cmul(gtm, ep)
        part = []
        for c in range(2):
            e_r = te[c] * s + tm[c] * p_r
            eta_j = dr.cross(n, dr.cross(d, e[c]) + dr.cross(d_r, e_r))
            m_s = dr.cross(e[c] + e_r, n)
            part.append(eta_j - dr.cross(r_hat, m_s))
        rad.append(part)
    return [[(dr.dot(p, rad[q][0]), dr.dot(p, rad[q][1])) for q in range(2)] for p in receive]
