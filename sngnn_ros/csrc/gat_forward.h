/*
 * The whole forward pass of sngnn_ros._gat_kernel (see gat_kernel.c), written once
 * for a vector width: gat_kernel.c includes this file once per instruction-set
 * level, with
 *
 *   VL         floats per vector, the level's native width (16 AVX-512, 8 AVX2,
 *              4 SSE2 / NEON): a GCC vector type wider than the hardware's lives
 *              in memory, so one width for every level made the AVX2 build slower
 *              than the SSE2 one;
 *   TILE_ROWS(nv)  rows of a matmul register tile nv vectors wide (its nv x rows
 *              accumulators, nv weight vectors and a broadcast must fit the level's
 *              vector registers);
 *   PANEL_VECS the widest panel of a matmul, in vectors (a last 3 vectors are one
 *              panel too);
 *   FN(name)   the name with the level's suffix;
 *
 * all four are undefined again at the end, ready for the next level.
 * The padded widths are multiples of the vector of the level in use, by default the
 * widest that the CPU runs (gat_kernel.c, pad_floats), so every level it runs reads the
 * same packed weights.
 *
 * forward() runs every layer of the network for a range of poses in one call,
 * features included, so that a chunk of poses costs one release of the GIL
 * instead of a few dozen (the engine's worker threads then run side by side;
 * with tensor ops between kernel calls, two threads ran little faster than
 * one). Poses are taken in blocks small enough that one block's buffers stay
 * in the core's L2 cache; every pose is its own graph, so a block runs all
 * layers before the next block starts.
 *
 * Projections (the matmuls) use padded layouts: a layer's packed weight is
 * (k_in x zpad) and its bias (zpad), zpad = H*C rounded up to whole vectors with zero
 * columns (at least (H-1)*C + C8 of them, C8 = C rounded up to 8, see logits()), so
 * each output row is whole vectors; zc rows have stride zpad. The attention logits
 * are not columns of the matmul (4 of a hidden layer's 52 columns made it 56 or 64
 * wide): logits() computes them from z, 8 poses at a time, into a pose-major buffer.
 */
typedef float FN(vec) __attribute__((vector_size(4 * VL)));
typedef float FN(vecu) __attribute__((vector_size(4 * VL), aligned(4)));
/* 8 floats in every build, so that the logits' sums run in the same order in each */
typedef float FN(v8) __attribute__((vector_size(32), aligned(4)));

/* o[m][0:VL nv] = b + sum_k x[m][k] w[k][:], for nr (<= 8) rows and nv (<= 4) vectors;
 * with `idx`, row m is x[idx[m]] (and o[idx[m]]) instead. */
static inline __attribute__((always_inline)) void
FN(gemm_tile)(const float *restrict x, int64_t ldx, int64_t kdim, const float *restrict w,
              int64_t ldw, const float *restrict b, float *restrict o, int64_t ldo,
              const int nr, const int nv, const int32_t *restrict idx)
{
    FN(vec) acc[8][4];
    const float *xr[8];
    for (int r = 0; r < nr; ++r)
        xr[r] = x + (idx != NULL ? (int64_t)idx[r] : r) * ldx;
    for (int r = 0; r < nr; ++r)
        for (int v = 0; v < nv; ++v)
            acc[r][v] = *(const FN(vecu) *)(b + VL * v);
    for (int64_t k = 0; k < kdim; ++k) {
        FN(vec) wv[4];
        for (int v = 0; v < nv; ++v)
            wv[v] = *(const FN(vecu) *)(w + k * ldw + VL * v);
        for (int r = 0; r < nr; ++r) {
            const float xs = xr[r][k];
            for (int v = 0; v < nv; ++v)
                acc[r][v] += xs * wv[v];
        }
    }
    for (int r = 0; r < nr; ++r)
        for (int v = 0; v < nv; ++v)
            *(FN(vecu) *)(o + (idx != NULL ? (int64_t)idx[r] : r) * ldo + VL * v) = acc[r][v];
}

#define GEMM_TILE(NR, NV)                                                                  \
    (idx != NULL ? FN(gemm_tile)(x, ldx, kdim, w + c0, ncols, b + c0, o + c0, ldo, NR, NV,     \
                                 idx + m0)                                                 \
                 : FN(gemm_tile)(x + m0 * ldx, ldx, kdim, w + c0, ncols, b + c0,            \
                                 o + m0 * ldo + c0, ldo, NR, NV, NULL))
/* the rows of one panel: whole tiles, then one tile of the rows left (each row's sums
 * run over k in the same order whatever the tile, so the tiling never changes a bit) */
#define GEMM_PANEL(NV)                                                                    \
    do {                                                                                   \
        enum { TR = TILE_ROWS(NV) };                                                       \
        int64_t m0 = 0;                                                                    \
        for (; m0 + TR <= m; m0 += TR)                                                     \
            GEMM_TILE(TR, NV);                                                             \
        switch (m - m0) {                                                                  \
        case 7: GEMM_TILE(TR > 7 ? 7 : 1, NV); break;                                      \
        case 6: GEMM_TILE(TR > 6 ? 6 : 1, NV); break;                                      \
        case 5: GEMM_TILE(TR > 5 ? 5 : 1, NV); break;                                      \
        case 4: GEMM_TILE(TR > 4 ? 4 : 1, NV); break;                                      \
        case 3: GEMM_TILE(TR > 3 ? 3 : 1, NV); break;                                      \
        case 2: GEMM_TILE(TR > 2 ? 2 : 1, NV); break;                                      \
        case 1: GEMM_TILE(1, NV); break;                                                   \
        default: break;                                                                    \
        }                                                                                  \
    } while (0)

/* o (m x ncols, rows ldo apart) = x (m x kdim, rows ldx apart) @ w (kdim x ncols) + b, in
 * panels of up to PANEL_VECS vectors (a last 3 vectors: one panel of 3); with `idx` (a
 * constant NULL or not at each call), the m rows x[idx[i]] into o[idx[i]]: a selection's
 * rows that are on, in whole tiles however short their runs of poses are. */
static __attribute__((noinline)) void
FN(gemm)(const float *restrict x, int64_t ldx, int64_t m, int64_t kdim,
         const float *restrict w, int64_t ncols, const float *restrict b, float *restrict o,
         int64_t ldo, const int32_t *restrict idx)
{
    for (int64_t c0 = 0, nv; c0 < ncols; c0 += nv * VL) {
        const int64_t left = (ncols - c0) / VL;
        nv = left <= PANEL_VECS || left == 3 ? left : PANEL_VECS;
        if (nv == 4)
            GEMM_PANEL(4);
        else if (nv == 3)
            GEMM_PANEL(3);
        else if (nv == 2)
            GEMM_PANEL(2);
        else
            GEMM_PANEL(1);
    }
}

/* Layer 1's projection of every row for poses p0..p0+nq-1, features computed here.
 *
 * Row kinds (rmeta[3 r] = kind, offset of its weights, offset of its constant;
 * geom[4 r] = x, y, sin, cos of the row's angle):
 *   ROW_CONST        the robot: the constant only;
 *   ROW_ENTITY       human / object at (x, y) facing the angle: distance, bearing
 *                    (sin, cos) from the robot, facing relative to the robot (sin, cos);
 *   ROW_POINT_ANGLE  wall / interaction: distance to (x, y), the angle relative to
 *                    the robot (sin, cos);
 *   ROW_ROOM         distance to the closest of the n_h humans (0 with none), n_h.
 * as sngnn_ros.core.graph.featurize_blocks computes them (in double, rounded to
 * float); the projection is const + sum_i f_i W[i]. */
static inline __attribute__((always_inline)) void
FN(first_layer)(const double *restrict poses, int64_t p0, int64_t nq, int64_t n_rows,
                const int64_t *restrict rmeta, const double *restrict geom,
                const double *restrict humans, int64_t n_h, const float *restrict pool,
                int64_t zpad, float *restrict zc, double *restrict trig,
                const int64_t *restrict sel, const uint8_t *restrict on)
{
    double *cy = trig, *sy = trig + nq;
    for (int64_t q = 0; q < nq; ++q) {
        cy[q] = cos(poses[3 * (p0 + q) + 2]);
        sy[q] = sin(poses[3 * (p0 + q) + 2]);
    }
    const int64_t nvec = zpad / VL;
    for (int64_t r = 0; r < n_rows; ++r) {
        const int64_t kind = rmeta[3 * r];
        const float *w = pool + rmeta[3 * r + 1], *c = pool + rmeta[3 * r + 2];
        const double gx = geom[4 * r], gy = geom[4 * r + 1];
        const double gs = geom[4 * r + 2], gc = geom[4 * r + 3];
        for (int64_t q = 0; q < nq; ++q) {
            if (on != NULL && !on[r * nq + q])
                continue;
            const double px = poses[3 * (p0 + q)], py = poses[3 * (p0 + q) + 1];
            float f[5];
            int nf = 0;
            if (kind == ROW_ENTITY || kind == ROW_POINT_ANGLE) {
                const double dx = gx - px, dy = gy - py;
                const double lx = cy[q] * dx + sy[q] * dy, ly = -sy[q] * dx + cy[q] * dy;
                const double d = sqrt(lx * lx + ly * ly);
                f[nf++] = (float)d;
                if (kind == ROW_ENTITY) {
                    f[nf++] = d > 1e-12 ? (float)(ly / d) : 0.0f;
                    f[nf++] = d > 1e-12 ? (float)(lx / d) : 1.0f;
                }
                /* sin and cos of (angle - yaw) */
                f[nf++] = (float)(gs * cy[q] - gc * sy[q]);
                f[nf++] = (float)(gc * cy[q] + gs * sy[q]);
            } else if (kind == ROW_ROOM) {
                /* the n_h people present (with a selection: those switched on here) */
                const int64_t *hr = sel != NULL ? sel + 5 : NULL; /* person i's row */
                double best = 0.0;
                int64_t n = 0;
                for (int64_t i = 0; i < n_h; ++i) {
                    if (hr != NULL && !on[hr[i] * nq + q])
                        continue;
                    const double dx = humans[2 * i] - px, dy = humans[2 * i + 1] - py;
                    const double d = sqrt(dx * dx + dy * dy);
                    best = n++ == 0 || d < best ? d : best;
                }
                f[nf++] = (float)best;
                f[nf++] = (float)n;
            }
            float *o = zc + (r * nq + q) * zpad;
            for (int64_t v = 0; v < nvec; ++v) {
                FN(vec) acc = *(const FN(vecu) *)(c + VL * v);
                for (int i = 0; i < nf; ++i)
                    acc += f[i] * *(const FN(vecu) *)(w + i * zpad + VL * v);
                *(FN(vecu) *)(o + VL * v) = acc;
            }
        }
    }
}

/* *o = s[0..8) - sub, lane i the sum of the lanes of s[i] (three rounds of pairwise sums,
 * the same in every build) */
static inline __attribute__((always_inline)) void FN(sum8)(const FN(v8) *s, float sub,
                                                           float *o)
{
    FN(v8) t[4], u[2];
    for (int i = 0; i < 4; ++i)
        t[i] = SHUFFLE8(s[2 * i], s[2 * i + 1], 0, 8, 2, 10, 4, 12, 6, 14)
               + SHUFFLE8(s[2 * i], s[2 * i + 1], 1, 9, 3, 11, 5, 13, 7, 15);
    for (int i = 0; i < 2; ++i)
        u[i] = SHUFFLE8(t[2 * i], t[2 * i + 1], 0, 1, 8, 9, 4, 5, 12, 13)
               + SHUFFLE8(t[2 * i], t[2 * i + 1], 2, 3, 10, 11, 6, 7, 14, 15);
    *(FN(v8) *)o = SHUFFLE8(u[0], u[1], 0, 1, 2, 3, 8, 9, 10, 11)
                   + SHUFFLE8(u[0], u[1], 4, 5, 6, 7, 12, 13, 14, 15) - sub;
}

/* s[i] = the lane-wise products p[i][0..n) * a[0..n), n a multiple of 8, summed over the
 * 8-float steps (lane j of s[i] holds the terms c = j mod 8; sum8 adds the lanes) */
static inline __attribute__((always_inline)) void
FN(dots8)(const float *const *p, const float *restrict a, int64_t n, FN(v8) *s)
{
    FN(v8) av = *(const FN(v8) *)a;
    for (int i = 0; i < 8; ++i)
        s[i] = *(const FN(v8) *)p[i] * av;
    for (int64_t c = 8; c < n; c += 8) {
        av = *(const FN(v8) *)(a + c);
        for (int i = 0; i < 8; ++i)
            s[i] += *(const FN(v8) *)(p[i] + c) * av;
    }
}

/* The attention logits of rows 0..n_rows-1 at poses 0..nq-1 from their z (+ bias):
 * lg[(r * 2H + t) * lgs + q] = att_t . z[r][q][h C : h C + C] - ab[t], h = t mod H
 * (t < H: a_src, else a_dst), that is a . (W x) as the folded weights' columns gave it.
 * att holds the 2H vectors zero-padded to C8 = C rounded up to 8, then ab[2H] (each
 * vector . the bias). Eight poses at a time: each pose's products in 8 lanes, then one
 * sum8 for the 8 poses (lgs: nq rounded up to 8 at least). z is read C8 columns from
 * each head's start, which zpad leaves room for (those columns are 0 or the next
 * head's, times att's zero padding). With a selection (`on`), a row's a_src is -inf
 * where it is off (its z was not computed there: attend_row gives it weight 0), and
 * groups of 8 poses where it is off throughout are not computed. */
static inline __attribute__((always_inline)) void
FN(logits)(const float *restrict zc, int64_t nq, int64_t stride, int64_t n_rows,
           int64_t heads, int64_t units, const float *restrict att, float *restrict lg,
           int64_t lgs, const uint8_t *restrict on)
{
    const int64_t c8 = (units + 7) / 8 * 8;
    const float *ab = att + 2 * heads * c8;
    for (int64_t r = 0; r < n_rows; ++r) {
        const float *zr = zc + r * nq * stride;
        float *lr = lg + r * 2 * heads * lgs;
        for (int64_t q0 = 0; q0 < nq; q0 += 8) {
            const int64_t n8 = nq - q0 < 8 ? nq - q0 : 8;
            int n_on = 8;
            if (on != NULL) {
                n_on = 0;
                for (int64_t i = 0; i < n8; ++i)
                    n_on += on[r * nq + q0 + i];
                if (n_on < n8)
                    for (int64_t t = 0; t < heads; ++t)
                        for (int64_t i = 0; i < n8; ++i)
                            lr[t * lgs + q0 + i] = -INFINITY; /* overwritten where on */
                if (n_on == 0)
                    continue;
            }
            const float *z[8]; /* past the block's end: its last pose again */
            for (int i = 0; i < 8; ++i)
                z[i] = zr + (q0 + (i < n8 ? i : n8 - 1)) * stride;
            for (int64_t t = 0; t < 2 * heads; ++t) {
                const float *a = att + t * c8, *zt[8];
                for (int i = 0; i < 8; ++i)
                    zt[i] = z[i] + (t % heads) * units;
                FN(v8) s[8];
                FN(dots8)(zt, a, c8, s);
                if (n_on == 8 || t >= heads) {
                    FN(sum8)(s, ab[t], lr + t * lgs + q0);
                } else { /* a_src where the row is on */
                    float tmp[8];
                    FN(sum8)(s, ab[t], tmp);
                    for (int64_t i = 0; i < n8; ++i)
                        if (on[r * nq + q0 + i])
                            lr[t * lgs + q0 + i] = tmp[i];
                }
            }
        }
    }
}

/* The h-space layer's logits from its input rows x (n wide, n a multiple of 8): a_src of
 * rows 0..n_src-1 and a_dst of rows 0..n_dst-1 (lg as logits() lays it out), x . u_t with
 * u_t = W_h a_t (the folded weights' logit columns, 2H vectors of n floats). */
static inline __attribute__((always_inline)) void
FN(logits_x)(const float *restrict x, int64_t nq, int64_t n, int64_t n_src, int64_t n_dst,
             int64_t heads, const float *restrict u, float *restrict lg, int64_t lgs)
{
    for (int64_t r = 0; r < n_src; ++r) {
        const float *xr = x + r * nq * n;
        float *lr = lg + r * 2 * heads * lgs;
        for (int64_t q0 = 0; q0 < nq; q0 += 8) {
            const int64_t n8 = nq - q0 < 8 ? nq - q0 : 8;
            const float *xi[8]; /* past the block's end: its last pose again */
            for (int i = 0; i < 8; ++i)
                xi[i] = xr + (q0 + (i < n8 ? i : n8 - 1)) * n;
            for (int64_t t = 0; t < (r < n_dst ? 2 * heads : heads); ++t) {
                const float *a = u + t * n;
                FN(v8) s8[8];
                FN(dots8)(xi, a, n, s8);
                FN(sum8)(s8, 0.0f, lr + t * lgs + q0);
            }
        }
    }
}

/* A layer whose output rows (n_out) are fewer than its input rows (n_in), in "h-space":
 * sum_j alpha_jh (W x_j + b) = W_h (sum_j alpha_jh x_j) + b, so a row with attention
 * projects its own weighted sum of the input rows x, head by head, instead of every
 * input row being projected (the layer before the robot's: its inputs' walls and
 * interactions are read by the room and the people only). The logits come from x
 * (logits_x); rows with only their self-loop are projected as in any layer. The
 * projections land in zc (rows zs floats apart: head h's upad columns start at h C),
 * then, every row done, out = act(z) (out may be x: no row is read after that). `sums`:
 * nq * H * n floats. lm: the layer's meta (see forward()). Not with a selection. */
static __attribute__((noinline)) void
FN(hspace_layer)(const float *x, int64_t nq, const int64_t *restrict lm,
                 const float *restrict pool, const int64_t *restrict graph, float alpha,
                 float *restrict zc, float *restrict lg, int64_t lgs, float *restrict work,
                 float *restrict sums, float *out)
{
    const int64_t n_in = lm[0], n_out = lm[1], heads = lm[2], units = lm[3], n = lm[4];
    const int64_t zpad = lm[5], upad = lm[13], hc = heads * units;
    const int64_t zs = hspace_stride(heads, units, zpad, upad);
    const int64_t *indptr = graph + lm[9], *indices = graph + lm[10];
    FN(logits_x)(x, nq, n, n_in, n_out, heads, pool + lm[16], lg, lgs);
    for (int64_t r = 0; r < n_out; ++r) {
        const int64_t k = indptr[r + 1] - indptr[r];
        const int64_t *nbr = indices + indptr[r];
        float *zr = zc + r * nq * zs;
        if (k == 1 && nbr[0] == r) { /* self-loop only: weight 1, every head at once */
            FN(gemm)(x + r * nq * n, n, nq, n, pool + lm[7], zpad, pool + lm[8], zr, zs, NULL);
        } else {
            attend_row(x, nq, n, heads, -n, sums, r, k, nbr, alpha, ACT_NONE, work, NULL, lg,
                       lgs, 0);
            for (int64_t h = 0; h < heads; ++h) /* in order: head h + 1 overwrites h's pad */
                FN(gemm)(sums + h * n, heads * n, nq, n, pool + lm[14] + h * n * upad, upad,
                         pool + lm[15] + h * upad, zr + h * units, zs, NULL);
        }
    }
    for (int64_t i = 0; i < n_out * nq; ++i) {
        memcpy(out + i * hc, zc + i * zs, (size_t)hc * sizeof(float));
        activate(out + i * hc, hc, (int)lm[6]);
    }
}

/* gat_layer_body for this build, out of line: with the forward pass's loops around it
 * inlined, its own loops had their constants spilled to the stack */
static __attribute__((noinline)) void
FN(layer_body)(const float *restrict zc, int64_t n_poses, int64_t stride, int64_t heads,
               int64_t units, float *restrict out, int64_t n_out,
               const int64_t *restrict indptr, const int64_t *restrict indices, float alpha,
               int act, float *restrict work, const uint8_t *restrict on,
               const float *restrict lg, int64_t lgs)
{
    gat_layer_body(zc, n_poses, stride, heads, units, out, n_out, indptr, indices, alpha, act,
                   work, on, lg, lgs);
}

/* The raw robot output out[p] of poses[p] (P x 3, double), p < n_poses.
 *
 * meta[LAYER_META l + ...] of layer l: n_in, n_out, heads, units, k_in (its input
 * width; unused for layer 0), zpad, act, weight offset, bias offset (both into
 * pool; unused for layer 0, whose weights the rows name), indptr offset,
 * indices offset (into graph), max in-degree, attention offset (into pool: see
 * logits()), then for a layer run in h-space (see hspace_layer; 0s otherwise) the
 * padded width upad of a head's projection, the offsets of the heads' weights
 * (H x (k_in x upad)) and biases (H x upad) and of the 2H folded logit columns
 * (2H x k_in). The workspace holds n_in0 * block * (max zpad + max H*C) floats (max
 * zpad: also hspace_stride's), then the logits (n_in0 * 2 max H * lgs floats, lgs =
 * block rounded up to 8), then hspace_layer's sums (block * max H * max H*C), then the
 * attention scratch (`scratch` = scratch_floats(max H, max degree) floats), then 2 * block doubles
 * (one float more, to align them), then, with a selection (`sel`, see select_rows in
 * gat_kernel.c; NULL: every row at every pose), `select_bytes` for the block's switches
 * and the selection's scratch. A row that is off at a pose is neither computed nor read
 * there. */
static void FN(forward)(const double *restrict poses, int64_t n_poses, float *restrict out,
                        int64_t n_layers, const int64_t *restrict meta,
                        const float *restrict alphas, const float *restrict pool,
                        const int64_t *restrict graph, const int64_t *restrict rmeta,
                        const double *restrict geom, const double *restrict humans, int64_t n_h,
                        int64_t block, float *restrict ws, int64_t max_zpad, int64_t max_hc,
                        int64_t max_h, int64_t scratch, const int64_t *restrict sel)
{
    const int64_t n0 = meta[0], lgs = (block + 7) / 8 * 8;
    float *zc = ws, *h = ws + n0 * block * max_zpad;
    float *lg = h + n0 * block * max_hc;
    float *hs_sums = lg + n0 * 2 * max_h * lgs; /* hspace_layer's: block * max H * max H*C */
    float *work = hs_sums + block * max_h * max_hc;
    const int64_t off = (int64_t)(work - ws) + scratch;
    double *trig = (double *)(ws + off + (off & 1)); /* 8-byte aligned */
    uint8_t *on = NULL;
    int32_t *on_idx = NULL, *on_start = NULL;
    if (sel != NULL) {
        on = (uint8_t *)(trig + 2 * block);
        on_idx = (int32_t *)(on + (n0 * block + 7) / 8 * 8);
        on_start = on_idx + n0 * block;
    }
    for (int64_t p0 = 0; p0 < n_poses; p0 += block) {
        const int64_t nq = n_poses - p0 < block ? n_poses - p0 : block;
        int64_t hc_prev = 0;
        if (sel != NULL) {
            select_rows(poses, p0, nq, n0, sel, geom, on,
                        (void *)(((uintptr_t)(on_start + n0 + 1) + 7) & ~(uintptr_t)7));
            /* on_idx: r nq + q of the rows on, row by row; on_start[r]: where row r's start */
            int32_t n = 0;
            for (int64_t r = 0; r < n0; ++r) {
                on_start[r] = n;
                for (int64_t q = 0; q < nq; ++q) {
                    on_idx[n] = (int32_t)(r * nq + q);
                    n += on[r * nq + q];
                }
            }
            on_start[n0] = n;
        }
        for (int64_t l = 0; l < n_layers; ++l) {
            const int64_t *lm = meta + LAYER_META * l;
            const int64_t n_in = lm[0], n_out = lm[1], heads = lm[2], units = lm[3];
            const int64_t zpad = lm[5], act = lm[6];
            if (l > 0 && lm[13] > 0) { /* fewer rows out than in: see hspace_layer */
                FN(hspace_layer)(h, nq, lm, pool, graph, alphas[l], zc, lg, lgs, work,
                                 hs_sums, h);
                hc_prev = heads * units;
                continue;
            }
            if (l == 0)
                FN(first_layer)(poses, p0, nq, n_in, rmeta, geom, humans, n_h, pool, zpad, zc,
                                trig, sel, on);
            else if (on == NULL)
                FN(gemm)(h, hc_prev, n_in * nq, hc_prev, pool + lm[7], zpad, pool + lm[8], zc,
                         zpad, NULL);
            else /* the (row, pose) pairs that are on, rows r < n_in first */
                FN(gemm)(h, hc_prev, on_start[n_in], hc_prev, pool + lm[7], zpad, pool + lm[8],
                         zc, zpad, on_idx);
            FN(logits)(zc, nq, zpad, n_in, heads, units, pool + lm[12], lg, lgs, on);
            FN(layer_body)(zc, nq, zpad, heads, units, h, n_out, graph + lm[9], graph + lm[10],
                           alphas[l], (int)act, work, on, lg, lgs);
            hc_prev = heads * units;
        }
        for (int64_t q = 0; q < nq; ++q)
            out[p0 + q] = h[q * hc_prev]; /* row 0 (the robot), first unit */
    }
}

#undef GEMM_PANEL
#undef GEMM_TILE
#undef FN
#undef TILE_ROWS
#undef PANEL_VECS
#undef VL
