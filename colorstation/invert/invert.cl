/* invert.cl - exact tetrahedral inversion of an RGB->XYZ LUT through a bin index.
 *
 * Computes, for every target XYZ y, the tetrahedron of the six-tetrahedra
 * subdivision that contains it and its node coordinates (paper eq. 7-10):
 *   (alpha, beta, gamma) = M_XYZ^-1 (y - X_0)                        eq. 7, 8
 *   inside: alpha, beta, gamma >= -EPS and alpha + beta + gamma <= 1 + EPS
 *           (each in [0, 1], as the paper says, is not sufficient: the sum
 *           condition closes the face opposite I_0)
 *   I = M_RGB (alpha, beta, gamma)^T + I_0, clipped to the node range  eq. 9, 10
 * Selection rule (as colorstation.invert.invert and the numpy reference):
 * the candidate with the largest min(alpha, beta, gamma, 1 - alpha - beta -
 * gamma), ties to the lowest tetrahedron index. A tetrahedron flagged
 * exclusive that holds the target with min barycentric > SHORTCUT is that
 * candidate, so the search stops there.
 *
 * Work-item mapping: one-dimensional; work-item i handles the RUN
 * consecutive targets [i*RUN, min(n, (i+1)*RUN)) in order and starts from
 * the previous target's tetrahedron (neighbouring pixels of an image mostly
 * share one, or lie a few faces away): it walks across the face of the most
 * negative barycentric for at most WALK tetrahedra, accepting one only when
 * it is exclusive and holds the target strictly. Otherwise the target's bin
 * is found with one table look-up per axis and its candidates are scanned.
 *
 * Limits: n * 3 < 2^31; the bin and tetrahedron counts fit in int.
 * Compile options (all required):
 *   -D REAL=float|double   arithmetic and buffer type (double needs cl_khr_fp64)
 *   -D RUN=<int>           targets per work-item
 *   -D N_FINE=<int>        fine cells per axis of the bin look-up table
 *   -D PACK=24             REALs per tetrahedron in `packed`
 *   -D EPS=<real>          inside tolerance (colorstation.invert.tolerances)
 *   -D SHORTCUT=<real>     strict-inside threshold for the early exit
 *   -D WALK=<int>          tetrahedra tried along the walk before the bin scan
 */

#if defined(cl_khr_fp64)
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
#endif

/* smaller of x, y; NaN when either is NaN comparison-wise (x < y is false) */
#define LESSER(x, y) ((x) < (y) ? (x) : (y))

/* min barycentric of y in tetrahedron t, and alpha, beta, gamma (eq. 7) */
inline REAL min_bary(__global const REAL *restrict packed, int t, REAL y0, REAL y1, REAL y2,
                     REAL *a, REAL *b, REAL *g)
{
    __global const REAL *p = packed + (size_t)t * PACK;
    const REAL d0 = y0 - p[0], d1 = y1 - p[1], d2 = y2 - p[2];
    *a = p[3] * d0 + p[4] * d1 + p[5] * d2;
    *b = p[6] * d0 + p[7] * d1 + p[8] * d2;
    *g = p[9] * d0 + p[10] * d1 + p[11] * d2;
    const REAL ab = LESSER(*a, *b), gd = LESSER(*g, (REAL)1 - *a - *b - *g);
    return LESSER(ab, gd);
}

__kernel void invert_tetra(
    const int n,                              /* number of targets */
    __global const REAL *restrict targets,             /* (n, 3) XYZ, row-major */
    __global const REAL *restrict packed,              /* (n_tet, PACK): X0, M_XYZ^-1, I0, M_RGB per tetrahedron */
    __global const uchar *restrict exclusive,          /* (n_tet,) 1 when no other interior overlaps it */
    __constant REAL *space,                   /* (18,): P (9, row-major), origin (3), lo (3), fine_scale (3) */
    __global const int *restrict fine_to_bin,          /* (3, N_FINE) bin along each axis of every fine cell */
    const int shape1,                         /* bins along axis 1 */
    const int shape2,                         /* bins along axis 2 */
    __global const int *restrict start,                /* (n_bins + 1,) CSR offsets of the candidate lists */
    __global const int *restrict tetra,                /* (n_entries,) candidates, increasing within a bin */
    __global const int *restrict neighbours,           /* (n_tet, 4) tetrahedron across the face opposite vertex k, -1 on the surface */
    __constant REAL *bounds,                  /* (6,): lowest (3) and highest (3) node of each axis */
    __global REAL *restrict coords,                    /* out (n, 3) node coordinates, NaN where not found */
    __global int *restrict found_tetra)                /* out (n,) chosen tetrahedron or -1 */
{
    const int first = (int)get_global_id(0) * RUN;
    const int last = min(n, first + RUN);
    const REAL P00 = space[0], P01 = space[1], P02 = space[2], P10 = space[3], P11 = space[4],
               P12 = space[5], P20 = space[6], P21 = space[7], P22 = space[8];
    const REAL o0 = space[9], o1 = space[10], o2 = space[11], lo0 = space[12], lo1 = space[13],
               lo2 = space[14], s0 = space[15], s1 = space[16], s2 = space[17];
    int prev = -1;
    for (int q = first; q < last; ++q) {
        const REAL y0 = targets[3 * q], y1 = targets[3 * q + 1], y2 = targets[3 * q + 2];
        int best = -1;
        REAL a = 0, b = 0, g = 0;
        const int finite = isfinite(y0) && isfinite(y1) && isfinite(y2);
        int t = finite ? prev : -1;
        for (int step = 0; step < WALK && t >= 0; ++step) {
            const REAL m = min_bary(packed, t, y0, y1, y2, &a, &b, &g);
            if (m > (REAL)SHORTCUT) {
                if (exclusive[t])
                    best = t;
                break;
            }
            const REAL d = (REAL)1 - a - b - g;        /* cross the face opposite the vertex */
            const int k = d == m ? 0 : (a == m ? 1 : (b == m ? 2 : 3));   /* of the smallest barycentric */
            t = neighbours[4 * t + k];
        }
        if (best < 0 && finite) {
            const REAL z0 = y0 - o0, z1 = y1 - o1, z2 = y2 - o2;
            const REAL f0 = (P00 * z0 + P01 * z1 + P02 * z2 - lo0) * s0;
            const REAL f1 = (P10 * z0 + P11 * z1 + P12 * z2 - lo1) * s1;
            const REAL f2 = (P20 * z0 + P21 * z1 + P22 * z2 - lo2) * s2;
            if (f0 >= 0 && f0 < N_FINE && f1 >= 0 && f1 < N_FINE && f2 >= 0 && f2 < N_FINE) {
                const int bin = (fine_to_bin[(int)f0] * shape1 + fine_to_bin[N_FINE + (int)f1]) * shape2
                                + fine_to_bin[2 * N_FINE + (int)f2];
                REAL best_m = -INFINITY, ta, tb, tg;
                for (int e = start[bin]; e < start[bin + 1]; ++e) {
                    const int t = tetra[e];
                    const REAL m = min_bary(packed, t, y0, y1, y2, &ta, &tb, &tg);
                    if (m > best_m) {                 /* strict: ties keep the lower index */
                        best_m = m; best = t; a = ta; b = tb; g = tg;
                        if (m > (REAL)SHORTCUT && exclusive[t])
                            break;
                    }
                }
                if (best_m < -(REAL)EPS)
                    best = -1;
            }
        }
        found_tetra[q] = best;
        if (best < 0) {
            coords[3 * q] = coords[3 * q + 1] = coords[3 * q + 2] = NAN;
            continue;
        }
        prev = best;
        __global const REAL *p = packed + (size_t)best * PACK;
        for (int r = 0; r < 3; ++r) {            /* eq. 9 */
            const REAL v = p[12 + r] + p[15 + 3 * r] * a + p[16 + 3 * r] * b + p[17 + 3 * r] * g;
            coords[3 * q + r] = clamp(v, bounds[r], bounds[3 + r]);
        }
    }
}
