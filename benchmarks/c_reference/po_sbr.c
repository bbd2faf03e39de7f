/* po_sbr.c: plain C PO-SBR monostatic RCS of a PEC triangle mesh (the baseline of issue 12).
 *
 * A square grid of parallel ray tubes per radar direction, specular bounces on two-sided PEC
 * triangles (binned-SAH BVH, Moller-Trumbore), one transmit polarization per trace, double
 * precision throughout, OpenMP over rows of the grid, no SIMD intrinsics, no packets. Two
 * radiation methods (--method):
 *   exit-aperture (default): the PO-SBR-Python algorithm, the baseline. Every ray bounces
 *     until it leaves or has made MAX_BOUNCES reflections, with no radiation at intermediate
 *     hits and no shadow tests; a ray that hit at least once then radiates once, from its last
 *     hit point, as the tube's delta^2 of exit aperture (flat phase, no footprint factor).
 *   per-hit: cornercal's physics. Every hit that sees the radar (shadow ray) re-radiates the PO
 *     current of its footprint, with the exact footprint integral of the tube's parallelogram.
 * Conventions: cornercal's CONVENTIONS (see README.md next to this file).
 *
 * Build: gcc -std=c99 -O3 -march=native -fopenmp po_sbr.c -o po_sbr -lm
 * Usage: po_sbr MESH FREQ_HZ RAYS_PER_WAVELENGTH MAX_BOUNCES
 *               [--cut THETA0 THETA1 STEP PHI]... [--dir THETA PHI]... [--pol V|H|both]
 *               [--method exit-aperture|per-hit] [--min-order N]
 *   --min-order N: per-hit, radiate only hits of bounce order >= N; exit-aperture, only rays
 *   that hit at least N times (default 1, all; checks only).
 * MESH (text): "n_vertices n_faces", then n_vertices lines "x y z" (m), then n_faces lines
 * "i j k" (0-based vertex indices). Angles in degrees.
 * Output: one JSON line per direction, then one JSON line of counters and timings.
 */
#include <math.h>
#include <omp.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#define C0 299792458.0
#define BINS 16
#define LEAF_MAX 4
#define STACK 64
#define MIN_COS 1e-6 /* floor on |n.d| (grazing footprints stay finite) */
/* Grid offset in cells (u, v): keeps rows of rays off a symmetric target's edges (cornercal's
 * GRID_SHIFT); it is not a trim, every cell of the 2R x 2R square is launched. */
#define SHIFT_U 0.0137
#define SHIFT_V 0.0071

typedef struct { double x, y, z; } v3;
static v3 vec(double x, double y, double z) { v3 r = {x, y, z}; return r; }
static v3 add(v3 a, v3 b) { return vec(a.x + b.x, a.y + b.y, a.z + b.z); }
static v3 sub(v3 a, v3 b) { return vec(a.x - b.x, a.y - b.y, a.z - b.z); }
static v3 mul(v3 a, double s) { return vec(a.x * s, a.y * s, a.z * s); }
static double dot(v3 a, v3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
static v3 cross(v3 a, v3 b) {
    return vec(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}
static double comp(v3 a, int k) { return k == 0 ? a.x : k == 1 ? a.y : a.z; }
static v3 mirror(v3 a, v3 n) { return sub(a, mul(n, 2.0 * dot(n, a))); } /* (I - 2nn^T) a */

/* ---------------------------------------------------------------- mesh and BVH */
typedef struct { v3 v0, e1, e2, n; double eps; } Tri; /* n unit; eps: |det| floor */
typedef struct { double lo[3], hi[3]; int first, count; } Node; /* count 0: inner, first = left */
typedef struct { double lo[3], hi[3]; } Box;

static Tri *tris;
static Node *nodes;
static int n_nodes, max_depth; /* traversal needs a stack of max_depth + 1 */

static void box_empty(Box *b) {
    for (int k = 0; k < 3; k++) { b->lo[k] = INFINITY; b->hi[k] = -INFINITY; }
}
static void box_grow(Box *b, v3 p) {
    for (int k = 0; k < 3; k++) {
        b->lo[k] = fmin(b->lo[k], comp(p, k));
        b->hi[k] = fmax(b->hi[k], comp(p, k));
    }
}
static void box_merge(Box *b, const Box *o) {
    for (int k = 0; k < 3; k++) {
        b->lo[k] = fmin(b->lo[k], o->lo[k]);
        b->hi[k] = fmax(b->hi[k], o->hi[k]);
    }
}
static double box_area(const Box *b) {
    double dx = b->hi[0] - b->lo[0], dy = b->hi[1] - b->lo[1], dz = b->hi[2] - b->lo[2];
    return (dx < 0) ? 0.0 : 2.0 * (dx * dy + dy * dz + dz * dx);
}

static Box *tbox;   /* per-triangle bounds */
static v3 *tcen;    /* per-triangle centroid */
static int *order;  /* triangle permutation (BVH order) */

/* Binned SAH (BINS bins per axis, all three axes); leaves of at most LEAF_MAX triangles. */
static void build(int ni, int first, int count, int depth) {
    if (depth > max_depth) max_depth = depth;
    Node *nd = &nodes[ni];
    Box b, cb;
    box_empty(&b); box_empty(&cb);
    for (int i = first; i < first + count; i++) {
        box_merge(&b, &tbox[order[i]]);
        box_grow(&cb, tcen[order[i]]);
    }
    memcpy(nd->lo, b.lo, sizeof b.lo); memcpy(nd->hi, b.hi, sizeof b.hi);
    if (count <= LEAF_MAX) { nd->first = first; nd->count = count; return; }
    int best_axis = -1, best_split = 0;
    double best_cost = INFINITY;
    for (int k = 0; k < 3; k++) {
        double lo = cb.lo[k], ext = cb.hi[k] - cb.lo[k];
        if (ext <= 0) continue;
        Box bb[BINS]; int bn[BINS] = {0};
        for (int i = 0; i < BINS; i++) box_empty(&bb[i]);
        for (int i = first; i < first + count; i++) {
            int j = (int)(BINS * (comp(tcen[order[i]], k) - lo) / ext);
            j = j < 0 ? 0 : j >= BINS ? BINS - 1 : j;
            bn[j]++; box_merge(&bb[j], &tbox[order[i]]);
        }
        double right_area[BINS]; int right_n[BINS];
        Box acc; box_empty(&acc); int cnt = 0;
        for (int i = BINS - 1; i > 0; i--) {
            box_merge(&acc, &bb[i]); cnt += bn[i];
            right_area[i] = box_area(&acc); right_n[i] = cnt;
        }
        box_empty(&acc); cnt = 0;
        for (int i = 0; i < BINS - 1; i++) { /* split between bin i and i+1 */
            box_merge(&acc, &bb[i]); cnt += bn[i];
            if (cnt == 0 || right_n[i + 1] == 0) continue;
            double cost = box_area(&acc) * cnt + right_area[i + 1] * right_n[i + 1];
            if (cost < best_cost) { best_cost = cost; best_axis = k; best_split = i; }
        }
    }
    int mid;
    if (best_axis < 0) { /* all centroids equal: split the list in half */
        mid = first + count / 2;
    } else {
        double lo = cb.lo[best_axis], ext = cb.hi[best_axis] - cb.lo[best_axis];
        int i = first, j = first + count - 1;
        while (i <= j) {
            int bin = (int)(BINS * (comp(tcen[order[i]], best_axis) - lo) / ext);
            bin = bin < 0 ? 0 : bin >= BINS ? BINS - 1 : bin;
            if (bin <= best_split) i++;
            else { int t = order[i]; order[i] = order[j]; order[j] = t; j--; }
        }
        mid = i;
    }
    int left = n_nodes;
    n_nodes += 2;
    nd->first = left; nd->count = 0;
    build(left, first, mid - first, depth + 1);
    build(left + 1, mid, first + count - mid, depth + 1);
}

/* Slab test: entry distance of the ray into the box, or INFINITY if it misses before tmax. */
static inline double box_hit(const Node *b, v3 o, v3 inv, double tmax) {
    double t0 = 0.0, t1 = tmax;
    for (int k = 0; k < 3; k++) {
        double ta = (b->lo[k] - comp(o, k)) * comp(inv, k);
        double tb = (b->hi[k] - comp(o, k)) * comp(inv, k);
        if (ta > tb) { double t = ta; ta = tb; tb = t; }
        t0 = ta > t0 ? ta : t0; /* (not fmin/fmax: without -ffast-math those are libm calls, */
        t1 = tb < t1 ? tb : t1; /*  several times slower; a NaN slab (0 * inf) constrains nothing) */
    }
    return t0 <= t1 ? t0 : INFINITY;
}

/* Moller-Trumbore, two-sided, edges inclusive. */
static inline int tri_hit(const Tri *tr, v3 o, v3 d, double *t) {
    v3 p = cross(d, tr->e2);
    double det = dot(tr->e1, p);
    if (fabs(det) < tr->eps) return 0;
    double inv = 1.0 / det;
    v3 s = sub(o, tr->v0);
    double u = dot(s, p) * inv;
    if (u < 0.0 || u > 1.0) return 0;
    v3 q = cross(s, tr->e1);
    double v = dot(d, q) * inv;
    if (v < 0.0 || u + v > 1.0) return 0;
    *t = dot(tr->e2, q) * inv;
    return 1;
}

/* Nearest hit (any_hit = 0: returns the triangle index or -1, *t_out its distance) or shadow
 * test (any_hit = 1: returns 1 at the first hit). */
static inline int trace(v3 o, v3 d, int any_hit, double *t_out) {
    v3 inv = vec(1.0 / d.x, 1.0 / d.y, 1.0 / d.z);
    int stack[STACK], sp = 0, best = -1;
    double tbest = INFINITY;
    if (box_hit(&nodes[0], o, inv, tbest) == INFINITY) return any_hit ? 0 : -1;
    stack[sp++] = 0;
    while (sp > 0) {
        const Node *nd = &nodes[stack[--sp]];
        if (nd->count > 0) {
            for (int i = nd->first; i < nd->first + nd->count; i++) {
                double t;
                if (tri_hit(&tris[i], o, d, &t) && t > 0.0 && t < tbest) {
                    if (any_hit) return 1;
                    tbest = t; best = i;
                }
            }
            continue;
        }
        int a = nd->first, b = a + 1;
        double ta = box_hit(&nodes[a], o, inv, tbest), tb = box_hit(&nodes[b], o, inv, tbest);
        if (ta > tb) { double t = ta; ta = tb; tb = t; int i = a; a = b; b = i; }
        if (tb < INFINITY) stack[sp++] = b; /* far child first: the near one is popped next */
        if (ta < INFINITY) stack[sp++] = a;
    }
    if (any_hit) return 0;
    *t_out = tbest;
    return best;
}

/* ---------------------------------------------------------------- input */
static int n_tris;
static v3 center;
static double radius;    /* max vertex distance from the centre (per-hit grid) */
static double half_diag; /* half the bounding-box diagonal (exit-aperture grid) */

static void read_mesh(const char *path) {
    FILE *f = fopen(path, "r");
    int nv, nf;
    if (!f || fscanf(f, "%d %d", &nv, &nf) != 2 || nv < 3 || nf < 1) {
        fprintf(stderr, "cannot read mesh %s\n", path); exit(2);
    }
    v3 *vs = malloc(sizeof(v3) * nv);
    v3 lo = vec(INFINITY, INFINITY, INFINITY), hi = vec(-INFINITY, -INFINITY, -INFINITY);
    for (int i = 0; i < nv; i++) {
        if (fscanf(f, "%lf %lf %lf", &vs[i].x, &vs[i].y, &vs[i].z) != 3) {
            fprintf(stderr, "bad vertex %d\n", i); exit(2);
        }
        lo = vec(fmin(lo.x, vs[i].x), fmin(lo.y, vs[i].y), fmin(lo.z, vs[i].z));
        hi = vec(fmax(hi.x, vs[i].x), fmax(hi.y, vs[i].y), fmax(hi.z, vs[i].z));
    }
    half_diag = 0.5 * sqrt(dot(sub(hi, lo), sub(hi, lo)));
    center = mul(add(lo, hi), 0.5); /* bounding-box centre; the scene is traced centred on it */
    radius = 0.0;
    for (int i = 0; i < nv; i++) {
        vs[i] = sub(vs[i], center);
        radius = fmax(radius, sqrt(dot(vs[i], vs[i])));
    }
    tris = malloc(sizeof(Tri) * nf);
    n_tris = 0;
    for (int i = 0; i < nf; i++) {
        int a, b, c;
        if (fscanf(f, "%d %d %d", &a, &b, &c) != 3 || a < 0 || b < 0 || c < 0 || a >= nv
            || b >= nv || c >= nv) {
            fprintf(stderr, "bad face %d\n", i); exit(2);
        }
        Tri t = {vs[a], sub(vs[b], vs[a]), sub(vs[c], vs[a]), {0, 0, 0}, 0};
        v3 nn = cross(t.e1, t.e2);
        double len = sqrt(dot(nn, nn));
        if (len == 0.0) continue; /* degenerate face */
        t.n = mul(nn, 1.0 / len);
        t.eps = 1e-12 * len; /* |det| = |d.n| |e1 x e2|: skip rays within 1e-12 of the plane */
        tris[n_tris++] = t;
    }
    fclose(f);
    free(vs);
    if (n_tris == 0) { fprintf(stderr, "no non-degenerate face in %s\n", path); exit(2); }
}

static void build_bvh(void) {
    tbox = malloc(sizeof(Box) * n_tris);
    tcen = malloc(sizeof(v3) * n_tris);
    order = malloc(sizeof(int) * n_tris);
    for (int i = 0; i < n_tris; i++) {
        v3 a = tris[i].v0, b = add(a, tris[i].e1), c = add(a, tris[i].e2);
        box_empty(&tbox[i]); box_grow(&tbox[i], a); box_grow(&tbox[i], b); box_grow(&tbox[i], c);
        tcen[i] = mul(add(add(a, b), c), 1.0 / 3.0);
        order[i] = i;
    }
    nodes = malloc(sizeof(Node) * 2 * n_tris);
    n_nodes = 1;
    build(0, 0, n_tris, 0);
    if (max_depth + 1 >= STACK) { fprintf(stderr, "BVH deeper than %d levels\n", STACK); exit(2); }
    Tri *sorted = malloc(sizeof(Tri) * n_tris); /* triangles in leaf order */
    for (int i = 0; i < n_tris; i++) sorted[i] = tris[order[i]];
    free(tris); tris = sorted;
    free(tbox); free(tcen); free(order);
}

/* ---------------------------------------------------------------- PO-SBR */
typedef struct { double theta, phi; v3 r, th, ph; } Dir;

static double sinc(double z) { return fabs(z) < 1e-4 ? 1.0 - z * z / 6.0 : sin(z) / z; }

static long long n_hits, n_casts, n_shadow, n_radiated;
static int min_order = 1; /* per-hit: radiate hits of order >= min_order; exit-aperture: rays
                           * that hit at least min_order times (1: all, the default) */

/* Thread-private sums, 4 doubles per direction, on cache lines of their own (no false sharing
 * with another thread's sums): *raw is what to free. */
static double *thread_sums(int n_dir, double **raw) {
    *raw = calloc(4 * (size_t)n_dir + 16, sizeof(double));
    if (!*raw) { fprintf(stderr, "out of memory\n"); exit(2); }
    return (double *)(((uintptr_t)*raw + 63) & ~(uintptr_t)63);
}

/* Method per-hit: trace every ray tube of every direction for transmit polarization q (0 = V =
 * theta-hat, 1 = H = phi-hat) and radiate every hit that sees the radar with the exact footprint
 * factor; acc[4 j + 2 p + c]: raw sum for direction j, receive p, re (c 0) / im (1). */
static void trace_pol(const Dir *dirs, int n_dir, int q, double k, double delta, int n_cells,
                      int max_bounces, double *acc) {
    const double r_off = 1.05 * radius, eps = 1e-7 * radius, area0 = delta * delta;
    const long long rows = (long long)n_cells * n_dir;
    long long hits = 0, casts = 0, shadow = 0, radiated = 0;
#pragma omp parallel reduction(+ : hits, casts, shadow, radiated)
    {
        double *raw, *mine = thread_sums(n_dir, &raw);
#pragma omp for schedule(dynamic, 1)
        for (long long row = 0; row < rows; row++) { /* one row of the grid: fixed j, u */
            const int j = (int)(row / n_cells), iu = (int)(row % n_cells);
            const Dir *D = &dirs[j];
            const double u = (iu - 0.5 * (n_cells - 1) + SHIFT_U) * delta;
            const v3 o_row = add(mul(D->r, r_off), mul(D->th, u));
            for (int iv = 0; iv < n_cells; iv++) {
                double v = (iv - 0.5 * (n_cells - 1) + SHIFT_V) * delta;
                v3 o = add(o_row, mul(D->ph, v));
                v3 d = mul(D->r, -1.0), e = q == 0 ? D->th : D->ph, a1 = D->th, a2 = D->ph;
                double s = 0.0;
                for (int bounce = 1; bounce <= max_bounces; bounce++) {
                    double t;
                    int hit = trace(o, d, 0, &t);
                    casts++;
                    if (hit < 0) break;
                    hits++;
                    v3 x = add(o, mul(d, t));
                    s += t;
                    v3 n = tris[hit].n;
                    if (dot(n, d) > 0) n = mul(n, -1.0); /* two-sided: normal toward the ray */
                    v3 start = add(x, mul(n, eps));
                    int visible = 1; /* a first hit sees the radar by construction */
                    if (bounce > 1) {
                        visible = dot(n, D->r) > 0;
                        if (visible) { shadow++; visible = !trace(start, D->r, 1, NULL); }
                    }
                    if (visible && bounce >= min_order) { /* PO radiation of the footprint */
                        double nd = dot(n, d);
                        if (nd > -MIN_COS) nd = -MIN_COS;
                        v3 w = sub(D->r, d);
                        double wd = dot(w, d);
                        double al1 = 0.5 * k * delta * (dot(w, a1) - wd * dot(n, a1) / nd);
                        double al2 = 0.5 * k * delta * (dot(w, a2) - wd * dot(n, a2) / nd);
                        double amp = area0 / -nd * sinc(al1) * sinc(al2);
                        double ph = k * (s - r_off - dot(D->r, x));
                        double re = amp * cos(ph), im = -amp * sin(ph);
                        double pth = 2.0 * (dot(D->th, d) * dot(n, e) - dot(D->th, e) * nd);
                        double pph = 2.0 * (dot(D->ph, d) * dot(n, e) - dot(D->ph, e) * nd);
                        double *m = &mine[4 * j];
                        m[0] += pth * re; m[1] += pth * im; m[2] += pph * re; m[3] += pph * im;
                        radiated++;
                    }
                    if (bounce == max_bounces) break;
                    v3 d2 = mirror(d, n);
                    e = mul(mirror(e, n), -1.0); /* E' = -E + 2(n.E)n */
                    a1 = mirror(a1, n); a2 = mirror(a2, n);
                    s += eps * dot(n, d2); /* the path keeps measuring between true hit points */
                    o = start; d = d2;
                }
            }
        }
#pragma omp critical
        for (int i = 0; i < 4 * n_dir; i++) acc[i] += mine[i];
        free(raw);
    }
    n_hits += hits; n_casts += casts; n_shadow += shadow; n_radiated += radiated;
}

/* Method exit-aperture (PO-SBR-Python's): every ray tube bounces (no radiation at intermediate
 * hits, no shadow tests) until it leaves the target or has made max_bounces reflections; a ray
 * that hit at least once then radiates once from its last hit point x, with its exit direction
 * d (the reflected one), exit field E and path s, as the tube's cross-section delta^2 of the
 * aperture field E_ap = E e^{-jkL}, H_ap = d x E_ap (flat phase, no footprint factor):
 *   B_theta = (-ph x E + th x H).d,  B_phi = (th x E + ph x H).d,  sum += delta^2 B e^{-jkL},
 * L = s - r_off - r.x; S = +jk/sqrt(4 pi) e^{2jk r.c} sum (main), i.e. sqrt(4 pi) times
 * PO-SBR-Python's (jk/4pi) delta^2 e^{jk r.x} B, in cornercal's normalisation. Same acc layout. */
static void trace_pol_exit(const Dir *dirs, int n_dir, int q, double k, double delta,
                           int n_cells, double r_off, int max_bounces, double *acc) {
    const double eps = 1e-7 * radius, area0 = delta * delta;
    const long long rows = (long long)n_cells * n_dir;
    long long hits = 0, casts = 0, radiated = 0;
#pragma omp parallel reduction(+ : hits, casts, radiated)
    {
        double *raw, *mine = thread_sums(n_dir, &raw);
#pragma omp for schedule(dynamic, 1)
        for (long long row = 0; row < rows; row++) { /* one row of the grid: fixed j, u */
            const int j = (int)(row / n_cells), iu = (int)(row % n_cells);
            const Dir *D = &dirs[j];
            const double u = (iu - 0.5 * (n_cells - 1) + SHIFT_U) * delta;
            const v3 o_row = add(mul(D->r, r_off), mul(D->th, u));
            for (int iv = 0; iv < n_cells; iv++) {
                double v = (iv - 0.5 * (n_cells - 1) + SHIFT_V) * delta;
                v3 o = add(o_row, mul(D->ph, v));
                v3 d = mul(D->r, -1.0), e = q == 0 ? D->th : D->ph, x = o;
                double s = 0.0, corr = 0.0; /* s: path to the last true hit point x */
                int n_hit = 0;
                for (int bounce = 1; bounce <= max_bounces; bounce++) {
                    double t;
                    int hit = trace(o, d, 0, &t);
                    casts++;
                    if (hit < 0) break; /* the ray leaves: it radiates from its last hit */
                    n_hit++;
                    x = add(o, mul(d, t));
                    s += t + corr; /* corr: the previous start's offset, projected on d */
                    v3 n = tris[hit].n;
                    if (dot(n, d) > 0) n = mul(n, -1.0); /* two-sided: normal toward the ray */
                    v3 d2 = mirror(d, n);
                    e = mul(mirror(e, n), -1.0); /* E' = -E + 2(n.E)n */
                    corr = eps * dot(n, d2);
                    o = add(x, mul(n, eps)); d = d2;
                }
                hits += n_hit;
                if (n_hit < 1 || n_hit < min_order) continue;
                radiated++;
                v3 h = cross(d, e); /* H_ap / e^{-jkL} (free-space units: |H| = |E|) */
                double bth = dot(add(cross(mul(D->ph, -1.0), e), cross(D->th, h)), d);
                double bph = dot(add(cross(D->th, e), cross(D->ph, h)), d);
                double ph = k * (s - r_off - dot(D->r, x));
                double re = area0 * cos(ph), im = -area0 * sin(ph); /* delta^2 e^{-jkL} */
                double *m = &mine[4 * j];
                m[0] += bth * re; m[1] += bth * im; m[2] += bph * re; m[3] += bph * im;
            }
        }
#pragma omp critical
        for (int i = 0; i < 4 * n_dir; i++) acc[i] += mine[i];
        free(raw);
    }
    n_hits += hits; n_casts += casts; n_radiated += radiated;
}

static void usage(void) {
    fprintf(stderr, "usage: po_sbr MESH FREQ_HZ RAYS_PER_WAVELENGTH MAX_BOUNCES [--cut THETA0 "
                    "THETA1 STEP PHI]... [--dir THETA PHI]... [--pol V|H|both] [--min-order N] "
                    "[--method exit-aperture|per-hit]\n");
    exit(2);
}

#define MAX_DIRS 1000000

static void add_dir(Dir *dirs, int *n_dir, double theta_deg, double phi_deg) {
    if (*n_dir >= MAX_DIRS) { fprintf(stderr, "more than %d directions\n", MAX_DIRS); exit(2); }
    double t = theta_deg * M_PI / 180.0, p = phi_deg * M_PI / 180.0;
    double st = sin(t), ct = cos(t), sp = sin(p), cp = cos(p);
    Dir D = {theta_deg, phi_deg, vec(st * cp, st * sp, ct), /* r-hat */
             vec(ct * cp, ct * sp, -st), vec(-sp, cp, 0.0)};  /* theta-hat = V, phi-hat = H */
    dirs[(*n_dir)++] = D;
}

int main(int argc, char **argv) {
    if (argc < 5) usage();
    const double freq = atof(argv[2]), rpw = atof(argv[3]);
    const int max_bounces = atoi(argv[4]);
    if (!(freq > 0) || !(rpw > 0) || max_bounces < 1) usage();
    Dir *dirs = malloc(sizeof(Dir) * MAX_DIRS);
    int n_dir = 0, pol_lo = 0, pol_hi = 1; /* transmit polarizations traced: 0 = V, 1 = H */
    int exit_aperture = 1; /* --method: exit-aperture (default) or per-hit */
    for (int i = 5; i < argc; i++) {
        if (!strcmp(argv[i], "--cut") && i + 4 < argc) {
            double t0 = atof(argv[i + 1]), t1 = atof(argv[i + 2]), step = atof(argv[i + 3]);
            if (!(step > 0)) usage();
            for (int m = 0; t0 + m * step <= t1 + 1e-9 * step; m++)
                add_dir(dirs, &n_dir, t0 + m * step, atof(argv[i + 4]));
            i += 4;
        } else if (!strcmp(argv[i], "--dir") && i + 2 < argc) {
            add_dir(dirs, &n_dir, atof(argv[i + 1]), atof(argv[i + 2]));
            i += 2;
        } else if (!strcmp(argv[i], "--method") && i + 1 < argc) {
            const char *m = argv[++i];
            if (!strcmp(m, "exit-aperture")) exit_aperture = 1;
            else if (!strcmp(m, "per-hit")) exit_aperture = 0;
            else usage();
        } else if (!strcmp(argv[i], "--min-order") && i + 1 < argc) {
            min_order = atoi(argv[++i]);
        } else if (!strcmp(argv[i], "--pol") && i + 1 < argc) {
            const char *p = argv[++i];
            if (!strcmp(p, "V")) { pol_lo = 0; pol_hi = 0; }
            else if (!strcmp(p, "H")) { pol_lo = 1; pol_hi = 1; }
            else if (!strcmp(p, "both")) { pol_lo = 0; pol_hi = 1; }
            else usage();
        } else usage();
    }
    if (n_dir == 0) usage();

    double t0 = omp_get_wtime();
    read_mesh(argv[1]);
    double t1 = omp_get_wtime();
    build_bvh();
    double t2 = omp_get_wtime();

    const double lambda = C0 / freq, k = 2.0 * M_PI / lambda, delta = lambda / rpw;
    /* per-hit: ceil(2R/delta) cells, R the bounding sphere about c, launch plane at 1.05 R;
     * exit-aperture: PO-SBR-Python's int(2R/delta), R half the bounding-box diagonal. */
    const int n_cells = exit_aperture ? (int)(2.0 * half_diag / delta)
                                      : (int)ceil(2.0 * radius / delta - 1e-9);
    const double r_off = 1.05 * (exit_aperture ? half_diag : radius);
    if (n_cells < 1) { fprintf(stderr, "ray spacing larger than the target\n"); exit(2); }
    double *acc[2] = {calloc(4 * (size_t)n_dir, sizeof(double)),
                      calloc(4 * (size_t)n_dir, sizeof(double))};
    for (int q = pol_lo; q <= pol_hi; q++) { /* one transmit polarization per trace */
        if (exit_aperture)
            trace_pol_exit(dirs, n_dir, q, k, delta, n_cells, r_off, max_bounces, acc[q]);
        else trace_pol(dirs, n_dir, q, k, delta, n_cells, max_bounces, acc[q]);
    }
    double t3 = omp_get_wtime();

    const char *name[2] = {"V", "H"};
    for (int j = 0; j < n_dir; j++) {
        /* S = -+jk/sqrt(4 pi) e^{2jk r.c} sum (per-hit: -, exit-aperture: +); e^{2jk r.c} moves
         * the reference from the centre to the origin */
        double g = (exit_aperture ? -1.0 : 1.0) * k / sqrt(4.0 * M_PI);
        double ph = 2.0 * k * dot(dirs[j].r, center);
        double fr = g * sin(ph), fi = -g * cos(ph); /* -j g e^{j ph} */
        double sr[4], si[4];
        int ch[4], n_ch = 0; /* channel 2 rx + tx; key "<rx><tx>" */
        for (int q = pol_lo; q <= pol_hi; q++)
            for (int p = 0; p < 2; p++) {
                double ar = acc[q][4 * j + 2 * p], ai = acc[q][4 * j + 2 * p + 1];
                sr[n_ch] = ar * fr - ai * fi; si[n_ch] = ar * fi + ai * fr; ch[n_ch++] = 2 * p + q;
            }
        printf("{\"theta_deg\": %.10g, \"phi_deg\": %.10g, \"sigma_m2\": {", dirs[j].theta, dirs[j].phi);
        for (int c = 0; c < n_ch; c++)
            printf("%s\"%s%s\": %.12g", c ? ", " : "", name[ch[c] / 2], name[ch[c] % 2],
                   sr[c] * sr[c] + si[c] * si[c]);
        printf("}, \"S_m\": {");
        for (int c = 0; c < n_ch; c++)
            printf("%s\"%s%s\": [%.15g, %.15g]", c ? ", " : "", name[ch[c] / 2], name[ch[c] % 2],
                   sr[c], si[c]);
        printf("}}\n");
    }
    const int n_pol = pol_hi - pol_lo + 1;
    printf("{\"summary\": true, \"method\": \"%s\", \"triangles\": %d, \"bvh_nodes\": %d, \"directions\": %d, "
           "\"bvh_depth\": %d, \"polarizations\": %d, \"grid_cells\": %d, \"spacing_m\": %.15g, \"radius_m\": %.15g, "
           "\"shift_cells\": [%g, %g], \"rays\": %lld, \"casts\": %lld, \"shadow_tests\": %lld, "
           "\"hits\": %lld, \"radiated\": %lld, \"threads\": %d, \"read_s\": %.6f, \"build_s\": %.6f, \"trace_s\": %.6f}\n",
           exit_aperture ? "exit-aperture" : "per-hit", n_tris, n_nodes, n_dir, max_depth, n_pol,
           n_cells, delta, exit_aperture ? half_diag : radius, SHIFT_U, SHIFT_V,
           (long long)n_cells * n_cells * n_dir * n_pol, n_casts, n_shadow, n_hits, n_radiated,
           omp_get_max_threads(), t1 - t0, t2 - t1, t3 - t2);
    return 0;
}
