"""The CadQuery (OpenCascade) path: B-rep solids and shells of the targets, for STEP export.

The B-rep is built in **millimetres** (what manufacturers and STEP files use, and where
OpenCascade's 1e-7 confusion tolerance is 0.1 nm); :func:`tessellate` returns trimesh meshes
in metres.

- ``thickness_m == 0``: the plates are faces sewn into one shell, so neighbouring plates share
  their B-rep edges (no gaps, no overlaps).
- ``thickness_m > 0``: each plate becomes a solid slab of that thickness behind its lit face
  (a prism over the plate polygon), so the lit faces are exactly the reflector's plates and
  neighbouring plates still meet along their shared inner edge. The slabs are separate solids
  of one compound, butt-jointed along that edge: behind the joint a plate pair leaves a
  wedge of the dihedral error's angle (open when acute, overlapping when obtuse), which no
  ray from the open side can reach and which the manufacturer fills or mitres when welding.
  (A boolean union of the slabs was tried: OpenCascade's fuse leaves sliver faces or invalid
  solids when dihedral errors of 1e-7 rad sit next to errors of degrees.)
- plate defects (:func:`defect_shape`): a bowed or out-of-flat plate is one bicubic B-spline
  face fitted to its deformation (1 µm) and trimmed by its straight outline; rough plates are
  faceted, one planar face per mesh triangle.
"""

from __future__ import annotations

import numpy as np
import trimesh

from geometry.targets import Plate, Sphere, Target

MM_PER_M = 1000.0


def _cq():
    import cadquery as cq  # imported lazily: OpenCascade takes about a second to load

    return cq


def _vec(p_m: np.ndarray):
    cq = _cq()
    return cq.Vector(*(float(v) * MM_PER_M for v in p_m))


def _face(vertices_m: np.ndarray):
    cq = _cq()
    wire = cq.Wire.makePolygon([_vec(p) for p in vertices_m], close=True)
    return cq.Face.makeFromWires(wire)


def target_shape(target: Target):
    """The B-rep (CadQuery Shape, millimetres) of a target."""
    cq = _cq()
    if isinstance(target, Sphere):
        return cq.Solid.makeSphere(target.radius_m * MM_PER_M, angleDegrees1=-90,
                                   angleDegrees2=90, angleDegrees3=360)
    plates = target.plates()
    if target.thickness_m == 0:
        faces = [_face(p.vertices_m) for p in plates]
        return faces[0] if len(faces) == 1 else cq.Shell.makeShell(faces)
    slabs = [cq.Solid.extrudeLinear(_face(p.vertices_m), _vec(-p.normal * target.thickness_m))
             for p in plates]
    return slabs[0] if len(slabs) == 1 else cq.Compound.makeCompound(slabs)


#: Chordal deflection (m) to which free-form faces (B-spline, Bézier: the smooth defect
#: plates of :func:`defect_shape`, a user's CAD surfaces) are triangulated, so that their form
#: is measured back (``flatness_m``) to about this size: 1 µm, as the surfaces' fit tolerance.
FREEFORM_TOLERANCE_M = 1e-6
#: Most triangles of one free-form face (the refinement stops there, coarser than asked).
MAX_FREEFORM_TRIANGLES = 1 << 18
FREEFORM_TYPES = ("BSPLINE", "BEZIER")


def tessellate(shape, tolerance_m: float = 1e-4, angular_tolerance_rad: float = 0.1,
               freeform_tolerance_m: float = FREEFORM_TOLERANCE_M) -> trimesh.Trimesh:
    """Triangulate a B-rep (millimetres) into a trimesh in metres with merged edge vertices.

    Planar faces are triangulated on their exact corner vertices; curved faces (the sphere) to
    a chordal ``tolerance_m`` (OpenCascade's relative deflection). Free-form faces (B-spline,
    Bézier) are refined further to a chordal deflection ``freeform_tolerance_m``
    (:func:`_refine_freeform`): OpenCascade's mesher leaves a bowed triangular plate bounded by
    straight edges as one triangle, whatever deflection it is asked for. Each solid of a
    compound is meshed on its own (closed, outward normals) and the pieces are concatenated
    without welding one to another.
    """
    solids = shape.Solids() if shape.ShapeType() == "Compound" else []
    if len(solids) > 1:
        return trimesh.util.concatenate([tessellate(s, tolerance_m, angular_tolerance_rad,
                                                    freeform_tolerance_m) for s in solids])
    if any(f.geomType() in FREEFORM_TYPES for f in shape.Faces()):
        vertices, faces = _tessellate_freeform(shape, tolerance_m, angular_tolerance_rad,
                                               freeform_tolerance_m)
    else:
        verts, tris = shape.tessellate(tolerance_m * MM_PER_M, angular_tolerance_rad)
        vertices = np.array([v.toTuple() for v in verts], dtype=float) / MM_PER_M
        faces = np.array(tris, dtype=np.int64)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    # Merge the per-face copies of edge vertices (OpenCascade duplicates them per face).
    mesh.merge_vertices(digits_vertex=12)
    mesh.remove_unreferenced_vertices()
    if mesh.is_watertight:
        trimesh.repair.fix_normals(mesh)
    return mesh


def _tessellate_freeform(shape, tolerance_m: float, angular_tolerance_rad: float,
                         freeform_tolerance_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(vertices_m, faces) of a shape with free-form faces: OpenCascade's triangulation of
    every face, the free-form ones refined in their parameter plane (:func:`_refine_freeform`)."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.TopAbs import TopAbs_REVERSED
    from OCP.TopLoc import TopLoc_Location

    shape.mesh(tolerance_m * MM_PER_M, angular_tolerance_rad)
    all_v, all_f, offset = [], [], 0
    for face in shape.Faces():
        loc = TopLoc_Location()
        poly = BRep_Tool.Triangulation_s(face.wrapped, loc)
        if poly is None:
            continue
        tris = np.array([[t.Value(k) for k in (1, 2, 3)] for t in
                         (poly.Triangle(i) for i in range(1, poly.NbTriangles() + 1))],
                        dtype=np.int64) - 1
        if face.geomType() in FREEFORM_TYPES and poly.HasUVNodes():
            uv = np.array([poly.UVNode(i).Coord() for i in range(1, poly.NbNodes() + 1)])
            verts_mm, tris = _refine_freeform(BRepAdaptor_Surface(face.wrapped), uv, tris,
                                              freeform_tolerance_m * MM_PER_M)
        else:
            trsf = loc.Transformation()
            verts_mm = np.array([poly.Node(i).Transformed(trsf).Coord()
                                 for i in range(1, poly.NbNodes() + 1)])
        if face.wrapped.Orientation() == TopAbs_REVERSED:
            tris = tris[:, ::-1]
        all_v.append(verts_mm / MM_PER_M)
        all_f.append(tris + offset)
        offset += len(verts_mm)
    return np.concatenate(all_v), np.concatenate(all_f)


def _refine_freeform(surface, uv: np.ndarray, tris: np.ndarray, deflection_mm: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Split every triangle of a face's parameter-plane triangulation into four (edge
    midpoints, conforming) until the surface lies within ``deflection_mm`` of the triangles at
    every edge midpoint and centroid (or :data:`MAX_FREEFORM_TRIANGLES` is reached). For a
    quadratic patch the chordal error peaks at most 4/3 of the largest edge-midpoint error, at
    the centroid, so the check at both bounds it. Returns (vertices_mm, triangles)."""

    def value(points_uv: np.ndarray) -> np.ndarray:
        return np.array([surface.Value(float(u), float(v)).Coord() for u, v in points_uv])

    xyz = value(uv)
    while True:
        edges = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]),
                        axis=1)
        uniq, inv = np.unique(edges, axis=0, return_inverse=True)
        mid_uv = 0.5 * (uv[uniq[:, 0]] + uv[uniq[:, 1]])
        mid_xyz = value(mid_uv)
        chord = np.linalg.norm(mid_xyz - 0.5 * (xyz[uniq[:, 0]] + xyz[uniq[:, 1]]), axis=1)
        centre = np.linalg.norm(value(uv[tris].mean(axis=1)) - xyz[tris].mean(axis=1), axis=1)
        if max(chord.max(), centre.max()) <= deflection_mm or \
                4 * len(tris) > MAX_FREEFORM_TRIANGLES:
            return xyz, tris
        mid = len(uv) + inv.reshape(3, -1).T  # per triangle: midpoints of ab, bc, ca
        a, b, c = tris.T
        ab, bc, ca = mid.T
        tris = np.concatenate([np.stack(t, axis=1) for t in
                               ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
        uv = np.concatenate([uv, mid_uv])
        xyz = np.concatenate([xyz, mid_xyz])


def cad_mesh(target: Target, tolerance_m: float = 1e-4) -> trimesh.Trimesh:
    """Mesh of a target through CadQuery; zero-thickness plates keep their lit-side normals."""
    mesh = tessellate(target_shape(target), tolerance_m)
    if not isinstance(target, Sphere) and target.thickness_m == 0:
        _orient_to_plates(mesh, target.plates())
    return mesh


def _orient_to_plates(mesh: trimesh.Trimesh, plates: list[Plate]) -> None:
    """Flip the triangles of an open shell so each faces the lit side of its plate."""
    normals = mesh.face_normals
    centers = mesh.triangles_center
    flip = np.zeros(len(mesh.faces), dtype=bool)
    for plate in plates:
        on_plate = np.abs((centers - plate.vertices_m[0]) @ plate.normal) < 1e-9
        flip |= on_plate & (normals @ plate.normal < 0)
    if flip.any():
        faces = mesh.faces.copy()
        faces[flip] = faces[flip][:, ::-1]
        mesh.faces = faces


#: Fit tolerance (mm) of a smooth defect plate's B-spline surface: 1 µm, far below the
#: λ/100 = 39 µm that matters at 77 GHz; checked at the fit grid's cell centres.
SURFACE_FIT_TOL_MM = 1e-3
#: Degree of the fitted surface in u and v (bicubic: the triangular bow 27 H b₀b₁b₂ and the
#: flatness modes are polynomials of degree ≤ 3 in each direction, so it holds them exactly).
SURFACE_FIT_DEGREE = 3
#: Points per side of the fit grid (a pitch of l/32, as the defect mesh's default grid).
FIT_GRID_POINTS = 33
#: Tolerances asked of OpenCascade's approximation, as fractions of the fit tolerance, tried in
#: turn until the surface meets the fit tolerance (its own Tol3D is exceeded by ~30 %).
FIT_REQUEST_FRACTIONS = (0.25, 1 / 16, 1 / 64)


def defect_shape(target: Target, defects, subdivisions: int | None = None):
    """The B-rep (millimetres) of a trihedral with plate defects (:mod:`geometry.defects`).

    - Smooth plates (bow, flatness zone, seam gaps; no roughness): **one face per plate**, a
      bicubic B-spline surface fitted through the deformed plate
      (:func:`smooth_plate_face`, fit tolerance :data:`SURFACE_FIT_TOL_MM`) and trimmed by the
      plate's outline. Where w = 0 (a bow's three edges, a flatness zone's fold lines) the
      edges are straight lines and, without a seam gap, shared by neighbouring plates (the
      three faces are sewn into one shell); a flatness zone's outer edges follow the surface.
      A plate without bow or flatness is a planar face. With a seam gap the plates are three
      faces of one compound, apart.
    - Rough plates (roughness > 0): a faceted surface of the defect mesh's planar triangles,
      sewn into one shell per plate (the shells of one compound). Roughness is a drawing's
      Ra, not a shape a CAD draws; one face per triangle gives large files (10⁵ faces for
      LC = 2 mm on l = 0.1 m), so the ``geometry`` command caps it.

    ``subdivisions`` is the grid of the faceted path (:func:`geometry.defects.defect_arrays`).
    """
    from geometry.defects import check_defects, defect_arrays, deformations

    cq = _cq()
    if defects.roughness_rq_m > 0:
        verts, faces, owner = defect_arrays(target, defects, subdivisions)
        shells = []
        for k in np.unique(owner):
            tri_faces = [_face(verts[f]) for f in faces[owner == k]]
            shells.append(cq.Shell.makeShell(tri_faces))
        return cq.Compound.makeCompound(shells)
    check_defects(target, defects)
    plate_faces = [smooth_plate_face(d) for d in deformations(target, defects)]
    if defects.seam_gap_m > 0:
        return cq.Compound.makeCompound(plate_faces)
    return cq.Shell.makeShell(plate_faces)


def _plate_frame_mm(plate: Plate) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Frame (mm) of a plate's bounding rectangle: origin (its corner of least local
    coordinates), e₁ along the first edge, e₂ = n × e₁ in the plane, and its size (w, h)."""
    v_mm = plate.vertices_m * MM_PER_M
    e1 = (v_mm[1] - v_mm[0]) / np.linalg.norm(v_mm[1] - v_mm[0])
    e2 = np.cross(plate.normal, e1)
    local = (v_mm - v_mm[0]) @ np.stack([e1, e2], axis=1)
    lo, hi = local.min(axis=0), local.max(axis=0)
    origin = v_mm[0] + lo[0] * e1 + lo[1] * e2
    return origin, e1, e2, hi - lo


def _w_mm(dfm, origin, e1, e2, x_mm: np.ndarray, y_mm: np.ndarray) -> np.ndarray:
    """Smooth displacement w (mm) at local coordinates (mm) of the plate's rectangle (the
    bow and flatness formulas extended beyond the plate: they are defined everywhere)."""
    from geometry.defects import point_to_param

    pts_m = (origin + x_mm[:, None] * e1 + y_mm[:, None] * e2) / MM_PER_M
    return dfm.smooth_w(point_to_param(dfm.plate, pts_m)) * MM_PER_M


def fit_plate_surface(dfm, tol_mm: float = SURFACE_FIT_TOL_MM):
    """A bicubic B-spline surface (mm) through a plate's deformation, and its fit error (mm).

    The surface is a height field z = w(x, y) over the plate's bounding rectangle in the
    plate's frame (OpenCascade ``GeomAPI_PointsToBSplineSurface`` on a regular grid of
    :data:`FIT_GRID_POINTS` per side, so the surface's parameters are the local coordinates x,
    y in mm), placed on the plate: point origin + x e₁ + y e₂ + w n. OpenCascade's own
    tolerance is tightened (:data:`FIT_REQUEST_FRACTIONS`) until the surface meets ``tol_mm``
    at every grid point and cell centre; the largest error there is returned beside it.
    Raises RuntimeError if none does.
    """
    from OCP.GeomAbs import GeomAbs_C2
    from OCP.GeomAPI import GeomAPI_PointsToBSplineSurface
    from OCP.gp import gp_Ax3, gp_Dir, gp_Pnt, gp_Trsf
    from OCP.TColStd import TColStd_Array2OfReal

    origin, e1, e2, size = _plate_frame_mm(dfm.plate)
    count = FIT_GRID_POINTS
    xs, ys = np.linspace(0.0, size[0], count), np.linspace(0.0, size[1], count)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    z = _w_mm(dfm, origin, e1, e2, gx.ravel(), gy.ravel()).reshape(count, count)
    heights = TColStd_Array2OfReal(1, count, 1, count)
    for i in range(count):
        for j in range(count):
            heights.SetValue(i + 1, j + 1, float(z[i, j]))
    # the check points: the grid and the cell centres (between the data)
    cx, cy = np.meshgrid(0.5 * (xs[1:] + xs[:-1]), 0.5 * (ys[1:] + ys[:-1]), indexing="ij")
    qx, qy = np.concatenate([gx.ravel(), cx.ravel()]), np.concatenate([gy.ravel(), cy.ravel()])
    want = np.concatenate([z.ravel(), _w_mm(dfm, origin, e1, e2, cx.ravel(), cy.ravel())])
    for fraction in FIT_REQUEST_FRACTIONS:
        fit = GeomAPI_PointsToBSplineSurface()
        # X0 = Y0 = 0: OpenCascade starts the parameter range at 0 whatever X0 is.
        fit.Init(heights, 0.0, float(xs[1] - xs[0]), 0.0, float(ys[1] - ys[0]),
                 SURFACE_FIT_DEGREE, SURFACE_FIT_DEGREE, GeomAbs_C2, fraction * tol_mm)
        if not fit.IsDone():
            continue
        surface = fit.Surface()
        got = np.array([surface.Value(float(a), float(b)).Z()
                        for a, b in zip(qx, qy, strict=True)])
        err = float(np.abs(got - want).max())
        if err <= tol_mm:
            place = gp_Trsf()  # local (x, y, w) -> the plate in the reflector frame (mm)
            place.SetTransformation(gp_Ax3(gp_Pnt(*map(float, origin)),
                                           gp_Dir(*map(float, dfm.plate.normal)),
                                           gp_Dir(*map(float, e1))), gp_Ax3())
            surface.Transform(place)
            return surface, err
    raise RuntimeError(f"no B-spline surface within {tol_mm} mm of plate {dfm.plate.name}")


#: An outline edge along which the deformation stays below this (mm, OpenCascade's confusion
#: tolerance) is a straight line; others (the outer edges of a flatness zone) follow the surface.
STRAIGHT_EDGE_MM = 1e-7
#: Samples along an outline edge to decide whether it stays straight.
EDGE_SAMPLES = 65


def smooth_plate_face(dfm, tol_mm: float = SURFACE_FIT_TOL_MM):
    """One face (CadQuery Face, mm) of a smooth defect plate: the surface of
    :func:`fit_plate_surface` trimmed by the plate's outline.

    Each edge runs between the deformed plate's corners over the 2-D line between the
    corners' local coordinates (the surface's parameters). Where the deformation vanishes on
    the edge (bow: every edge; flatness: the fold lines) the edge is a straight 3-D line (unit
    speed, as its 2-D line, so their parameters agree) and neighbouring plates share it;
    elsewhere (the outer edges of a flatness zone, which move with the plate) its 3-D curve is
    built from the surface (``BRepLib.BuildCurves3d``). The edge tolerances are recomputed from
    the actual curve-to-surface distance (``BRepLib.SameParameter``) and the face checked with
    ``BRepCheck_Analyzer``. A plate without bow or flatness is a planar face.
    """
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace, BRepBuilderAPI_MakeWire
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.BRepLib import BRepLib

    cq = _cq()
    if dfm.bow_m == 0 and not np.any(dfm.flatness_c):
        return _face(dfm.plate.vertices_m)
    surface, _ = fit_plate_surface(dfm, tol_mm)
    origin, e1, e2, _ = _plate_frame_mm(dfm.plate)
    local = (dfm.plate.vertices_m * MM_PER_M - origin) @ np.stack([e1, e2], axis=1)
    wire = BRepBuilderAPI_MakeWire()
    for a in range(len(local)):
        wire.Add(_outline_edge(dfm, surface, origin, e1, e2, local[a],
                               local[(a + 1) % len(local)]))
    face = BRepBuilderAPI_MakeFace(surface, wire.Wire(), True).Face()
    BRepLib.SameParameter_s(face, 1e-7, True)
    if not BRepCheck_Analyzer(face).IsValid():
        raise RuntimeError(f"the B-rep face of plate {dfm.plate.name} is not valid")
    return cq.Face(face)


def _outline_edge(dfm, surface, origin, e1, e2, start: np.ndarray, end: np.ndarray):
    """The edge (TopoDS) of a plate's outline from local point ``start`` to ``end`` (mm) on
    ``surface``, with its exact 2-D curve (see :func:`smooth_plate_face`)."""
    from OCP.BRep import BRep_Builder
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge
    from OCP.BRepLib import BRepLib
    from OCP.Geom2d import Geom2d_Line
    from OCP.gp import gp_Dir2d, gp_Pnt2d
    from OCP.TopLoc import TopLoc_Location

    step = end - start
    length = float(np.hypot(*step))
    line = Geom2d_Line(gp_Pnt2d(*map(float, start)), gp_Dir2d(*map(float, step)))
    s = np.linspace(0.0, 1.0, EDGE_SAMPLES)[:, None]
    along = start + s * step
    w_max = float(np.abs(_w_mm(dfm, origin, e1, e2, along[:, 0], along[:, 1])).max())
    if w_max > STRAIGHT_EDGE_MM:
        edge = BRepBuilderAPI_MakeEdge(line, surface, 0.0, length).Edge()
        BRepLib.BuildCurves3d_s(edge)
        return edge
    edge = BRepBuilderAPI_MakeEdge(surface.Value(*map(float, start)),
                                   surface.Value(*map(float, end))).Edge()
    builder = BRep_Builder()
    builder.UpdateEdge(edge, line, surface, TopLoc_Location(), 1e-7)
    builder.Range(edge, surface, TopLoc_Location(), 0.0, length)
    return edge


def distance_to_shape_m(shape, points_m: np.ndarray) -> np.ndarray:
    """Distance (m) from each point (m) to a B-rep (mm): the nearest point of its faces,
    edges included (``BRepExtrema_DistShapeShape``)."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeVertex
    from OCP.BRepExtrema import BRepExtrema_DistShapeShape
    from OCP.gp import gp_Pnt

    out = np.empty(len(points_m))
    for k, p in enumerate(np.asarray(points_m, dtype=float) * MM_PER_M):
        vertex = BRepBuilderAPI_MakeVertex(gp_Pnt(*map(float, p))).Vertex()
        dist = BRepExtrema_DistShapeShape(vertex, shape.wrapped)
        out[k] = dist.Value() / MM_PER_M
    return out
