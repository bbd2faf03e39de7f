"""The project's own full-wave references (issue 22, item 2): the checked-in data, read only.

The data were made with bempp-cl by scripts/fullwave/make_references.py (docs/fullwave.md);
these tests never import or run bempp. They check that the files are what docs/fullwave.md
says they are: the two meshes agree, the solver's symmetries and reciprocity hold, and the
pipeline checks (PEC sphere against Mie, plates at normal incidence against 4πA²/λ²) pass.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.constants

from validation import fullwave

PRESENT = fullwave.available()
TRIHEDRALS = [t for t in ("tri3", "tri4", "tri3_err") if t in PRESENT]
PERFECT = [t for t in ("tri3", "tri4") if t in PRESENT]

#: largest |fine - coarse| allowed over the co-polar main lobe (within 10 dB of the cut's peak)
MAIN_LOBE_DB = 0.1


def _db(x):
    return 10.0 * np.log10(x)


@pytest.fixture(scope="module", params=PRESENT)
def ref(request):
    return request.param, fullwave.load(request.param)


def test_the_targets_are_there():
    """At least the plate and the 3λ trihedral are checked in; every file is small."""
    assert {"plate3", "tri3"} <= set(PRESENT), PRESENT
    for t in PRESENT:
        assert fullwave.path(t).stat().st_size < 1_000_000
    assert (fullwave.DATA_DIR / "validation.json").stat().st_size < 1_000_000


def test_layout_units_and_provenance(ref):
    name, ds = ref
    assert tuple(ds["sigma_m2"].dims) == ("mesh", "theta", "phi", "rx", "tx")
    assert list(ds["mesh"].values) == ["coarse", "fine"]
    assert list(ds["rx"].values) == ["V", "H"] and list(ds["tx"].values) == ["V", "H"]
    for v in ds.data_vars:
        assert ds[v].attrs.get("units"), v
    a = ds.attrs
    assert a["target"] == name
    assert a["freq_hz"] == 77e9
    assert math.isclose(a["wavelength_m"], scipy.constants.c / 77e9, rel_tol=1e-12)
    assert a["fine_unknowns"] > a["coarse_unknowns"] > 1000
    assert "EFIE" in a["formulation"] and "RWG" in a["formulation"]
    assert a["script"] == "scripts/fullwave/make_references.py"
    assert "e^{+jwt}" in a["conventions"]
    size = a["leg_m"] if "leg_m" in a else a["side_m"]
    lam = a["leg_lambda"] if "leg_lambda" in a else a["side_lambda"]
    assert math.isclose(size, lam * a["wavelength_m"], rel_tol=1e-12)
    # the bempp cross-checks the script ran (its own RHS and far field against bempp's)
    for mesh in ("coarse", "fine"):
        assert a[f"{mesh}_check_rhs_rel_err"] < 1e-12
        assert a[f"{mesh}_check_farfield_rel_err"] < 1e-12
        assert a[f"{mesh}_peak_rss_gb"] < 8


def test_sigma_is_the_square_of_s(ref):
    _, ds = ref
    S = fullwave.scattering_matrix(ds)
    np.testing.assert_allclose(ds["sigma_m2"].values, np.abs(S.values) ** 2, rtol=1e-12)


def test_meshes_agree_over_the_main_lobe(ref):
    """Coarse and fine meshes agree within 0.1 dB where the co-pol is within 10 dB of its peak."""
    _, ds = ref
    for phi in ds["phi"].values:
        for ch in ("V", "H"):
            d = fullwave.mesh_difference_db(ds, ch, ch, float(phi), within_db=10.0)
            assert d < MAIN_LOBE_DB, (float(phi), ch, d)


def test_plate_normal_incidence_near_po():
    """3λ plate, normal incidence: σ within 0.5 dB below 4πA²/λ² (PO); VV = HH at φ = 0, where
    x ↔ y (a symmetry of the mesh too) swaps the two; at φ = 45° the fields lie along and
    across the mesh's cell diagonals, and VV, HH differ by the mesh's anisotropy (< 0.01 dB)."""
    ds = fullwave.load("plate3")
    po = fullwave.sigma_po_plate_normal_m2(ds.attrs["side_m"], ds.attrs["wavelength_m"])
    s = ds["sigma_m2"].sel(theta=0.0)
    for mesh in ("coarse", "fine"):
        for phi in ds["phi"].values:
            vv = float(s.sel(mesh=mesh, phi=phi, rx="V", tx="V"))
            hh = float(s.sel(mesh=mesh, phi=phi, rx="H", tx="H"))
            assert -0.5 < _db(vv / po) < 0.0, (mesh, phi, _db(vv / po))
            assert abs(_db(vv / hh)) < (1e-6 if phi == 0.0 else 1e-2), (mesh, phi)


def test_plate_phase_at_normal_incidence():
    """S at θ = 0 has the PO phase −j (e^{+jωt}, phase reference the plate centre) to ~2°."""
    ds = fullwave.load("plate3")
    S = fullwave.scattering_matrix(ds).sel(mesh="fine", theta=0.0, phi=0.0, rx="V", tx="V")
    assert abs(np.degrees(np.angle(complex(S))) + 90.0) < 2.0


def test_plate_cross_pol_vanishes_in_the_mesh_symmetry_plane():
    """φ = 45° is a mirror plane of the plate and of its mesh: VH, HV at round-off."""
    ds = fullwave.load("plate3")
    s = ds["sigma_m2"].sel(phi=45.0)
    co = s.sel(rx="V", tx="V").max()
    assert float(s.sel(rx="V", tx="H").max() / co) < 1e-9
    assert float(s.sel(rx="H", tx="V").max() / co) < 1e-9


@pytest.mark.parametrize("name", PERFECT)
def test_perfect_trihedral_boresight(name):
    """Boresight: VV = HH (C3v symmetry of the reflector and its mesh), no cross-pol, and σ
    within 1.5 dB of PO's 4π l⁴/(3λ²) (the edge-diffracted field interferes with the corner
    return, either way: −0.37 dB at 3λ, +0.82 dB at 4λ)."""
    ds = fullwave.load(name)
    b = ds["boresight_sigma_m2"]
    po = fullwave.sigma_po_boresight_m2(ds.attrs["leg_m"], ds.attrs["wavelength_m"])
    for mesh in ("coarse", "fine"):
        vv = float(b.sel(mesh=mesh, rx="V", tx="V"))
        hh = float(b.sel(mesh=mesh, rx="H", tx="H"))
        assert abs(_db(vv / hh)) < 1e-3, (mesh, _db(vv / hh))
        assert float(b.sel(mesh=mesh, rx="V", tx="H")) / vv < 1e-8
        assert abs(_db(vv / po)) < 1.5, _db(vv / po)
    fine = float(b.sel(mesh="fine", rx="V", tx="V"))
    coarse = float(b.sel(mesh="coarse", rx="V", tx="V"))
    assert abs(_db(fine / coarse)) < MAIN_LOBE_DB


@pytest.mark.parametrize("name", PERFECT)
def test_perfect_trihedral_no_cross_pol_in_its_mirror_plane(name):
    """φ = 45° is a mirror plane of the perfect trihedral and its mesh: no cross-pol there."""
    ds = fullwave.load(name)
    s = ds["sigma_m2"].sel(phi=45.0)
    co = float(s.sel(rx="V", tx="V").max())
    assert float(s.sel(rx="V", tx="H").max()) / co < 1e-8


@pytest.mark.parametrize("name", TRIHEDRALS)
def test_reciprocity_vh_equals_hv(name):
    """VH = HV to the solver's tolerance wherever the cross-pol is within 30 dB of the co-pol."""
    ds = fullwave.load(name)
    s = ds["sigma_m2"]
    vh, hv = s.sel(rx="V", tx="H"), s.sel(rx="H", tx="V")
    co = np.maximum(s.sel(rx="V", tx="V"), s.sel(rx="H", tx="H"))
    mask = (vh > co * 1e-3).values
    if name == "tri3_err":
        assert mask.sum() > 10  # the skewed trihedral has a real cross-pol off its planes
    if mask.any():
        assert float(np.max(np.abs(_db(vh / hv)).values[mask])) < 1e-4
    S = fullwave.scattering_matrix(ds)
    rel = np.abs(S.sel(rx="V", tx="H") - S.sel(rx="H", tx="V")) / np.abs(S.sel(rx="V", tx="V"))
    assert float(rel.max()) < 1e-5


def test_skewed_trihedral_has_cross_pol():
    """Dihedral errors (2°, −1.5°, 1°) break the mirror symmetry: cross-pol at φ = 45°."""
    if "tri3_err" not in PRESENT:
        pytest.skip("tri3_err not computed")
    ds = fullwave.load("tri3_err")
    s = ds["sigma_m2"].sel(mesh="fine", phi=45.0)
    assert float((s.sel(rx="V", tx="H") / s.sel(rx="V", tx="V")).max()) > 1e-4
    assert ds.attrs["dihedral_errors_deg"].tolist() == [2.0, -1.5, 1.0]


def test_pipeline_checks_sphere_and_plates():
    """PEC sphere against the Mie series, plates at normal incidence against PO."""
    v = fullwave.load_validation()
    for rec in v["sphere_mie"]:
        assert rec["err_db"] < 0.3, rec
        assert abs(rec["phase_err_deg"]) < 3.0, rec
        assert rec["cross_pol_rel"] < 1e-5, rec
    plates = v["plate_normal_incidence"]
    assert {p["side_lambda"] for p in plates} >= {1.0, 2.0}
    for p in plates:
        assert -1.5 < p["VV_over_po_db"] < 0.5, p
        assert abs(_db(p["sigma_VV_m2"] / p["sigma_HH_m2"])) < 1e-4
