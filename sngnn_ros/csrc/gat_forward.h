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
 * The padded widths are multiples of the widest level's vector that the CPU runs
 * (gat_kernel.c, pad_floats), so every level it runs reads the same packed weights.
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
 * (k_in x spad) and its bias (spad), spad = S rounded up to whole vectors with zero
 * columns, so each output row is whole vectors; zc rows have stride spad, which
 * gat_layer accepts like any stride >= H*C + 2H.
 */
typedef float FN(vec) __attribute__((vector_size(4 * VL)));
typedef float FN(vecu) __attribute__((vector_size(4 * VL), aligned(4)));

/* o[m][0:VL nv] = b + sum_k x[m][k] w[k][:], for nr (<= 8) rows and nv (<= 4) vectors. */
static inline __attribute__((always_inline)) void
FN(gemm_tile)(const float *restrict x, int64_t ldx, int64_t kdim, const float *restrict w,
              int64_t ldw, const float *restrict b, float *restrict o, int64_t ldo,
              const int nr, const int nv)
{
    FN(vec) acc[8][4];
    for (int r = 0; r < nr; ++r)
        for (int v = 0; v < nv; ++v)
            acc[r][v] = *(const FN(vecu) *)(b + VL * v);
    for (int64_t k = 0; k < kdim; ++k) {
        FN(vec) wv[4];
        for (int v = 0; v < nv; ++v)
            wv[v] = *(const FN(vecu) *)(w + k * ldw + VL * v);
        for (int r = 0; r < nr; ++r) {
            const float xs = x[r * ldx + k];
            for (int v = 0; v < nv; ++v)
                acc[r][v] += xs * wv[v];
        }
    }
    for (int r = 0; r < nr; ++r)
        for (int v = 0; v < nv; ++v)
            *(FN(vecu) *)(o + r * ldo + VL * v) = acc[r][v];
}

#define GEMM_TILE(NR, NV)                                                                  \
    FN(gemm_tile)(x + m0 * kdim, kdim, kdim, w + c0, spad, b + c0, o + m0 * spad + c0, spad,  \
                  NR, NV)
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

/* o (m x spad) = x (m x kdim) @ w (kdim x spad) + b, in panels of up to PANEL_VECS
 * vectors (a last 3 vectors: one panel of 3). */
static inline __attribute__((always_inline)) void
FN(gemm)(const float *restrict x, int64_t m, int64_t kdim, const float *restrict w,
         const float *restrict b, int64_t spad, float *restrict o)
{
    for (int64_t c0 = 0, nv; c0 < spad; c0 += nv * VL) {
        const int64_t left = (spad - c0) / VL;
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
                int64_t spad, float *restrict zc, double *restrict trig,
                const int64_t *restrict sel, const uint8_t *restrict on)
{
    double *cy = trig, *sy = trig + nq;
    for (int64_t q = 0; q < nq; ++q) {
        cy[q] = cos(poses[3 * (p0 + q) + 2]);
        sy[q] = sin(poses[3 * (p0 + q) + 2]);
    }
    const int64_t nvec = spad / VL;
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
            float *o = zc + (r * nq + q) * spad;
            for (int64_t v = 0; v < nvec; ++v) {
                FN(vec) acc = *(const FN(vecu) *)(c + VL * v);
                for (int i = 0; i < nf; ++i)
                    acc += f[i] * *(const FN(vecu) *)(w + i * spad + VL * v);
                *(FN(vecu) *)(o + VL * v) = acc;
            }
        }
    }
}

/* The raw robot output out[p] of poses[p] (P x 3, double), p < n_poses.
 *
 * meta[LAYER_META l + ...] of layer l: n_in, n_out, heads, units, k_in (its input
 * width; unused for layer 0), spad, act, weight offset, bias offset (both into
 * pool; unused for layer 0, whose weights the rows name), indptr offset,
 * indices offset (into graph), max in-degree. The workspace holds
 * n_in0 * block * (max spad + max H*C) floats, then the attention scratch
 * (`scratch` = scratch_floats(max H, max degree) floats), then 2 * block doubles
 * (one float more, to align them), then, with a selection (`sel`, see select_rows in
 * gat_kernel.c; NULL: every row at every pose), `select_bytes` for the block's switches
 * and the selection's scratch. A row that is off at a pose is neither computed nor read
 * there. */
static void FN(forward)(const double *restrict poses, int64_t n_poses, float *restrict out,
                        int64_t n_layers, const int64_t *restrict meta,
                        const float *restrict alphas, const float *restrict pool,
                        const int64_t *restrict graph, const int64_t *restrict rmeta,
                        const double *restrict geom, const double *restrict humans, int64_t n_h,
                        int64_t block, float *restrict ws, int64_t max_spad, int64_t max_hc,
                        int64_t scratch, const int64_t *restrict sel)
{
    const int64_t n0 = meta[0];
    float *zc = ws, *h = ws + n0 * block * max_spad;
    float *work = h + n0 * block * max_hc;
    const int64_t off = (int64_t)(work - ws) + scratch;
    double *trig = (double *)(ws + off + (off & 1)); /* 8-byte aligned */
    uint8_t *on = NULL;
    if (sel != NULL)
        on = (uint8_t *)(trig + 2 * block);
    for (int64_t p0 = 0; p0 < n_poses; p0 += block) {
        const int64_t nq = n_poses - p0 < block ? n_poses - p0 : block;
        int64_t hc_prev = 0;
        if (sel != NULL)
            select_rows(poses, p0, nq, n0, sel, geom, on, on + (n0 * block + 7) / 8 * 8);
        for (int64_t l = 0; l < n_layers; ++l) {
            const int64_t *lm = meta + LAYER_META * l;
            const int64_t n_in = lm[0], n_out = lm[1], heads = lm[2], units = lm[3];
            const int64_t spad = lm[5], act = lm[6];
            if (l == 0)
                FN(first_layer)(poses, p0, nq, n_in, rmeta, geom, humans, n_h, pool, spad, zc,
                                trig, sel, on);
            else if (on == NULL)
                FN(gemm)(h, n_in * nq, hc_prev, pool + lm[7], pool + lm[8], spad, zc);
            else /* each row's runs of poses where it is on */
                for (int64_t r = 0; r < n_in; ++r) {
                    const uint8_t *onr = on + r * nq;
                    for (int64_t q = 0; q < nq;) {
                        while (q < nq && !onr[q])
                            ++q;
                        const int64_t q0 = q;
                        while (q < nq && onr[q])
                            ++q;
                        if (q > q0)
                            FN(gemm)(h + (r * nq + q0) * hc_prev, q - q0, hc_prev, pool + lm[7],
                                     pool + lm[8], spad, zc + (r * nq + q0) * spad);
                    }
                }
            gat_layer_body(zc, nq, spad, heads, units, h, n_out, graph + lm[9], graph + lm[10],
                           alphas[l], (int)act, work, on);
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
