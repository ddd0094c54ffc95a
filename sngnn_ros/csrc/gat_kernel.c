/*
 * sngnn_ros._gat_kernel: the attention, aggregation and activation step of one
 * GAT layer over many poses of one scene, fused into a single pass.
 *
 * The engine (sngnn_ros/core/engine.py) computes each layer's projections with a
 * matmul, node-major: zc[n_in][P][S], S = H*C + 2H, each row holding
 * [z (+ bias) | a_src . z | a_dst . z] for one node at one pose. For every
 * output row r (0 <= r < n_out) with in-neighbour rows nbr[indptr[r]..indptr[r+1])
 * this kernel writes, per pose p and head h,
 *
 *     out[r][p][h*C + c] = act( sum_j softmax_j(LeakyReLU(a_src[j] + a_dst[r])) * z[j][c] )
 *
 * where a row whose only in-neighbour is itself has attention weight 1 and is
 * just act(z). Doing this in one pass replaces a dozen memory-bound tensor ops
 * per layer (gathers, logits, softmax, multiply-adds, copies, ELU); the matmuls
 * stay with the BLAS that PyTorch uses.
 *
 * Plain C and the CPython API only (no PyTorch or NumPy headers): tensors are
 * passed as addresses with their sizes, and the GIL is released while the
 * kernel runs, so the engine's worker threads run kernels in parallel.
 * exp is a branch-free polynomial (relative error ~1e-7 for x <= 0, the only
 * arguments it gets), so the loops vectorise; on x86-64 gat_layer is compiled
 * for x86-64-v4 (AVX-512), x86-64-v3 (AVX2 with FMA) and baseline and picked at
 * load time, and forward() once per vector width (AVX-512, AVX2 + FMA, 4-float
 * vectors: gat_forward.h), also picked at import. setup.py compiles with
 * -ffp-contract=fast, so that the
 * multiply-adds of the matmuls and polynomials are fused where the CPU has FMA
 * (about a third off the matmuls here).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && defined(__linux__) \
    && __GNUC__ >= 12
#define MULTIVERSION \
    __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#define ISA_LEVELS 1
#elif defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && defined(__linux__)
#define MULTIVERSION __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define MULTIVERSION
#endif

enum { ACT_NONE = 0, ACT_ELU = 1, ACT_RELU = 2 };
enum { BLOCK = 32 }; /* poses whose attention weights are computed together */

/* x rounded to the nearest integer, for |x| < 2^22: adding and removing 1.5 * 2^23
 * leaves no fraction bits (plain float adds, so it vectorises everywhere). */
static inline __attribute__((always_inline)) float round_nearest(float x)
{
    const float magic = 12582912.0f;
    return (x + magic) - magic;
}

/* For x <= 0 (larger x is not passed): exp(r) - 1 with x = n ln2 + r, |r| <= ln2/2,
 * and *scale = 2^n, so that exp(x) = 2^n (exp(r) - 1) + 2^n. Below -87 it is
 * clamped (exp(-87) ~ 1.6e-38: nothing a float sum notices). */
static inline __attribute__((always_inline)) float expm1_reduced(float x, float *scale)
{
    x = x < -87.0f ? -87.0f : x;
    float n = round_nearest(x * 1.44269504088896341f);
    float r = x - n * 0.693359375f; /* ln2 in two parts (Cephes expf) */
    r = r + n * 2.12194440e-4f;
    /* exp(r) - 1 = r + r^2 p(r): degree-5 minimax p (Cephes expf) */
    float p = 1.9875691500e-4f;
    p = p * r + 1.3981999507e-3f;
    p = p * r + 8.3334519073e-3f;
    p = p * r + 4.1665795894e-2f;
    p = p * r + 1.6666665459e-1f;
    p = p * r + 5.0000001201e-1f;
    int32_t e = ((int32_t)n + 127) << 23;
    memcpy(scale, &e, sizeof *scale);
    return p * r * r + r;
}

/* exp(x) for x <= 0 (the softmax weights). */
static inline __attribute__((always_inline)) float exp_nonpos(float x)
{
    float scale;
    float em1 = expm1_reduced(x, &scale);
    return scale * em1 + scale;
}

/* exp(x) - 1 for x <= 0, accurate near 0 (the negative branch of ELU). */
static inline __attribute__((always_inline)) float expm1_nonpos(float x)
{
    float scale;
    float em1 = expm1_reduced(x, &scale);
    return scale * em1 + (scale - 1.0f);
}

static inline __attribute__((always_inline)) void activate(float *restrict v, int64_t n,
                                                       int act)
{
    if (act == ACT_ELU) {
        for (int64_t i = 0; i < n; ++i) {
            float x = v[i];
            float neg = expm1_nonpos(x < 0.0f ? x : 0.0f);
            v[i] = x > 0.0f ? x : neg;
        }
    } else if (act == ACT_RELU) {
        for (int64_t i = 0; i < n; ++i)
            v[i] = v[i] > 0.0f ? v[i] : 0.0f;
    }
}

/* oq[h * n + c] += w[h * w_stride] * zq[h * vo + c], c < n: one neighbour's share of one
 * pose's output, every head (each head's z: vo = n = units; each head's sum of the
 * layer's input rows, see attend_row's `hspace`: vo = 0, n = the input's width). */
static inline __attribute__((always_inline)) void
add_weighted(float *restrict oq, const float *restrict zq, const float *restrict w,
             int64_t w_stride, int64_t heads, int64_t n, int64_t vo)
{
    for (int64_t h = 0; h < heads; ++h) {
        const float wj = w[h * w_stride];
        for (int64_t c = 0; c < n; ++c)
            oq[h * n + c] += wj * zq[h * vo + c];
    }
}

/* One output row r with in-neighbours nbr_all[0..k_all), for every pose, blocks of BLOCK
 * poses at a time.
 *
 * The attention logits come pose-major, lg[(row * 2 heads + t) * lgs + p] (t < heads:
 * a_src of head t, else a_dst of head t - heads), so that they are read along the
 * poses as the logits and their exps are laid out (work[(h * k + j) * BLOCK + q]):
 * both vectorise. The sum out = sum_j alpha_j z_j runs neighbour by neighbour
 * over the block's poses, so each neighbour's rows are read once, front to back, into
 * accumulators that stay in L1 (a high in-degree row, like the robot's in a crowd,
 * reads hundreds of neighbours: pose by pose that was a strided walk over all of them).
 *
 * `masked` (a constant at each call, so each call compiles to its own code): rows are
 * switched on and off per pose (on[row * n_poses + p], see select_rows), and the graph
 * at pose p is the one of the rows on there. Row r's output at a pose where it is off
 * is left unwritten (no row that is on reads it), and an in-neighbour that is off has
 * weight exactly 0 (its a_src is -inf there, see logits() in gat_forward.h) and its z
 * is not read: rows that are off hold whatever the buffers held. Per block only the
 * in-neighbours on at one of its poses at least are visited
 * (the robot's in a crowd: its nearest people, a fraction of them all).
 *
 * `units` > 0: zc holds each row's z (+ bias), and o[p][h C + c] = act(sum_j alpha_jh
 * z_j[h C + c]). `units` = -n (the h-space layer of gat_forward.h; neither masked nor
 * activated): zc holds the layer's input rows, n wide, and o[p][h n + c] = sum_j
 * alpha_jh x_j[c], the sum that the layer's weights of head h then project. */
static inline __attribute__((always_inline)) void
attend_row(const float *restrict zc, int64_t n_poses, int64_t stride, int64_t heads,
           int64_t units, float *restrict o, int64_t r, int64_t k_all,
           const int64_t *restrict nbr_all, float alpha, int act, float *restrict work,
           const uint8_t *restrict on, const float *restrict lg, int64_t lgs, const int masked)
{
    const int64_t n_add = units > 0 ? units : -units, vo = units > 0 ? units : 0;
    const int64_t hc = heads * n_add; /* floats of o per pose */
    const int64_t row = n_poses * stride;
    const uint8_t *onr = masked ? on + r * n_poses : NULL;
    const float *a_dst0 = lg + (r * 2 * heads + heads) * lgs;
    float *m = work + heads * k_all * BLOCK, *sum = m + BLOCK, *ad = sum + BLOCK;
    int32_t *list = (int32_t *)(ad + heads * BLOCK); /* masked: this block's in-neighbours */
#define NBR(j) (masked ? (int64_t)list[j] : nbr_all[j])
    for (int64_t p0 = 0; p0 < n_poses; p0 += BLOCK) {
        const int64_t nq = n_poses - p0 < BLOCK ? n_poses - p0 : BLOCK;
        int64_t k = k_all;
        if (masked) {
            k = 0;
            for (int64_t j = 0; j < k_all; ++j) {
                const uint8_t *onj = on + nbr_all[j] * n_poses + p0;
                int any = 0;
                for (int64_t q = 0; q < nq; ++q)
                    any |= onj[q] & onr[p0 + q];
                if (any)
                    list[k++] = (int32_t)nbr_all[j];
            }
            if (k == 0)
                continue; /* row r is off at every pose of the block */
        }
        for (int64_t h = 0; h < heads; ++h)
            for (int64_t q = 0; q < nq; ++q)
                ad[h * BLOCK + q] = !masked || onr[p0 + q] ? a_dst0[h * lgs + p0 + q] : 0.0f;
        for (int64_t j = 0; j < k; ++j) {
            const float *as = lg + NBR(j) * 2 * heads * lgs + p0;
            for (int64_t h = 0; h < heads; ++h) {
                float *wj = work + (h * k + j) * BLOCK;
                for (int64_t q = 0; q < nq; ++q) {
                    /* masked: a neighbour's a_src is -inf where it is off, and ad 0 where
                     * row r is off (any logits there) */
                    const float e = as[h * lgs + q] + ad[h * BLOCK + q];
                    wj[q] = e > 0.0f || (masked && e == -INFINITY) ? e : alpha * e;
                }
            }
        }
        for (int64_t h = 0; h < heads; ++h) {
            float *wh = work + h * k * BLOCK;
            for (int64_t q = 0; q < nq; ++q) {
                m[q] = wh[q];
                sum[q] = 0.0f;
            }
            for (int64_t j = 1; j < k; ++j)
                for (int64_t q = 0; q < nq; ++q)
                    m[q] = wh[j * BLOCK + q] > m[q] ? wh[j * BLOCK + q] : m[q];
            if (masked) /* a row that is on has its self-loop on: a finite maximum */
                for (int64_t q = 0; q < nq; ++q)
                    m[q] = m[q] == -INFINITY ? 0.0f : m[q];
            for (int64_t j = 0; j < k; ++j) {
                float *w = wh + j * BLOCK;
                for (int64_t q = 0; q < nq; ++q) {
                    const float x = w[q];
                    w[q] = masked && x == -INFINITY ? 0.0f : exp_nonpos(x - m[q]);
                    sum[q] += w[q];
                }
            }
            for (int64_t q = 0; q < nq; ++q)
                sum[q] = masked && !(sum[q] > 0.0f) ? 0.0f : 1.0f / sum[q];
            for (int64_t j = 0; j < k; ++j)
                for (int64_t q = 0; q < nq; ++q)
                    wh[j * BLOCK + q] *= sum[q];
        }
        float *ob = o + p0 * hc;
        memset(ob, 0, (size_t)(nq * hc) * sizeof(float)); /* 0 + w z = w z exactly */
        for (int64_t j = 0; j < k; ++j) {
            const float *zb = zc + NBR(j) * row + p0 * stride;
            const uint8_t *onj = masked ? on + NBR(j) * n_poses + p0 : NULL;
            for (int64_t q = 0; q < nq; ++q)
                if (!masked || (onj[q] && onr[p0 + q]))
                    add_weighted(ob + q * hc, zb + q * stride, work + j * BLOCK + q,
                                 k * BLOCK, heads, n_add, vo);
        }
        activate(ob, nq * hc, act);
    }
#undef NBR
}

/* Every output row r < n_out of one layer: z (+ bias) in zc[j][p][0:H*C] (row stride
 * `stride`), the logits in lg (see attend_row), the output in out[r][p][0:H*C]. */
static inline __attribute__((always_inline)) void
gat_layer_body(const float *restrict zc, int64_t n_poses, int64_t stride, int64_t heads,
               int64_t units, float *restrict out, int64_t n_out,
               const int64_t *restrict indptr, const int64_t *restrict indices, float alpha,
               int act, float *restrict work, const uint8_t *restrict on,
               const float *restrict lg, int64_t lgs)
{
    const int64_t hc = heads * units;
    const int64_t row = n_poses * stride; /* floats per node in zc */
    for (int64_t r = 0; r < n_out; ++r) {
        const int64_t k = indptr[r + 1] - indptr[r];
        const int64_t *nbr = indices + indptr[r];
        float *o = out + r * n_poses * hc;
        if (k == 1 && nbr[0] == r) { /* self-loop only: weight 1 */
            const float *z = zc + r * row;
            for (int64_t p = 0; p < n_poses; ++p) {
                if (on != NULL && !on[r * n_poses + p])
                    continue;
                memcpy(o + p * hc, z + p * stride, (size_t)hc * sizeof(float));
                activate(o + p * hc, hc, act);
            }
        } else if (on != NULL) {
            attend_row(zc, n_poses, stride, heads, units, o, r, k, nbr, alpha, act, work, on, lg,
                       lgs, 1);
        } else {
            attend_row(zc, n_poses, stride, heads, units, o, r, k, nbr, alpha, act, work, NULL,
                       lg, lgs, 0);
        }
    }
}

/* Floats of gat_layer's scratch: a block's attention weights (heads x in-degree), its
 * maxima and sums, its a_dst per head, and a list of in-neighbours (int32). */
static int64_t scratch_floats(int64_t heads, int64_t max_degree)
{
    return (heads * max_degree + 2 + heads) * BLOCK + max_degree; /* + attend_row's list */
}

/* gat_layer() for zc rows [z (+ bias) | a_src | a_dst]: the logits are copied pose-major
 * into lg (n_in * 2 heads * n_poses floats) first. */
MULTIVERSION
static void gat_layer(const float *restrict zc, int64_t n_poses, int64_t stride, int64_t heads,
                      int64_t units, float *restrict out, int64_t n_out,
                      const int64_t *restrict indptr, const int64_t *restrict indices,
                      float alpha, int act, float *restrict work, int64_t n_in,
                      float *restrict lg)
{
    const int64_t hc = heads * units;
    for (int64_t j = 0; j < n_in; ++j)
        for (int64_t t = 0; t < 2 * heads; ++t)
            for (int64_t p = 0; p < n_poses; ++p)
                lg[(j * 2 * heads + t) * n_poses + p] = zc[(j * n_poses + p) * stride + hc + t];
    gat_layer_body(zc, n_poses, stride, heads, units, out, n_out, indptr, indices, alpha, act,
                   work, NULL, lg, n_poses);
}

/* ------------------------------------------------------- the nearest entities
 *
 * A scene with more people (or objects) than the model learned from is scored,
 * at each pose, with only the nearest of them (sngnn_ros.core.engine, "nearest").
 * `sel` (int64) describes the rows that take part:
 *
 *   k_h, k_o, n_hr, n_or, n_ir,   the numbers kept (0: all) and of rows of each kind,
 *   hr[n_hr],                      the people's rows, in the people's order (the first
 *                                  n_h of them, forward()'s `humans`, are present now;
 *                                  the rest are walking people's predicted positions),
 *   orow[n_or],                    the objects' rows,
 *   (row, a, b)[n_ir]              each interaction's row and its two parties' rows.
 *
 * select_rows() switches on, per pose, the k_h people and k_o objects nearest to it
 * (ties: the earlier row), and the interactions whose two parties are both on;
 * every other row (robot, room, walls) is always on. */
static inline int key_less(const double *d2, int64_t a, int64_t b)
{
    return d2[a] < d2[b] || (d2[a] == d2[b] && a < b);
}

/* Reorder idx[0..n) so that idx[0..k) hold the k smallest keys (quickselect). */
static void select_smallest(const double *restrict d2, int64_t *restrict idx, int64_t n,
                            int64_t k)
{
    int64_t lo = 0, hi = n - 1;
    while (lo < hi) {
        const int64_t pivot = idx[lo + (hi - lo) / 2];
        int64_t i = lo, j = hi;
        while (i <= j) {
            while (key_less(d2, idx[i], pivot))
                ++i;
            while (key_less(d2, pivot, idx[j]))
                --j;
            if (i <= j) {
                const int64_t t = idx[i];
                idx[i++] = idx[j];
                idx[j--] = t;
            }
        }
        if (k - 1 <= j)
            hi = j;
        else if (k - 1 >= i)
            lo = i;
        else
            break;
    }
}

/* Switch on, at pose q, the rows of the k (< n) of rows[0..n) nearest (px, py); their
 * rows are off at q before. prev[0..k): the k chosen at the previous pose of the block
 * (`warm`), and on return the k chosen here. The previous pose's k bound the k-th
 * smallest key here by the largest of their keys, so with `warm` only the entities
 * within that bound (poses in Z-order: a few more than k) go through the quickselect. */
static void keep_nearest(const int64_t *restrict rows, int64_t n, int64_t k, double px,
                         double py, const double *restrict geom, uint8_t *restrict on,
                         int64_t nq, int64_t q, double *restrict d2, int64_t *restrict idx,
                         int64_t *restrict prev, const int warm)
{
    for (int64_t i = 0; i < n; ++i) {
        const double dx = geom[4 * rows[i]] - px, dy = geom[4 * rows[i] + 1] - py;
        d2[i] = dx * dx + dy * dy;
    }
    int64_t c = n;
    if (warm) {
        int64_t t = prev[0];
        for (int64_t j = 1; j < k; ++j)
            t = key_less(d2, t, prev[j]) ? prev[j] : t;
        c = 0;
        for (int64_t i = 0; i < n; ++i) { /* key_i <= key_t */
            idx[c] = i;
            c += (d2[i] < d2[t]) | ((d2[i] == d2[t]) & (i <= t));
        }
    } else {
        for (int64_t i = 0; i < n; ++i)
            idx[i] = i;
    }
    if (c > k)
        select_smallest(d2, idx, c, k);
    for (int64_t i = 0; i < k; ++i) {
        prev[i] = idx[i];
        on[rows[idx[i]] * nq + q] = 1;
    }
}

/* on[r * nq + q] for the rows r < n0 and poses p0 + q, q < nq. `scratch`: select_bytes
 * less the switches. */
static void select_rows(const double *restrict poses, int64_t p0, int64_t nq, int64_t n0,
                        const int64_t *restrict sel, const double *restrict geom,
                        uint8_t *restrict on, void *restrict scratch)
{
    const int64_t k_h = sel[0], k_o = sel[1], n_hr = sel[2], n_or = sel[3], n_ir = sel[4];
    const int64_t *hr = sel + 5, *orow = hr + n_hr, *ir = orow + n_or;
    const int64_t n = n_hr > n_or ? n_hr : n_or;
    double *d2 = scratch;
    int64_t *idx = (int64_t *)(d2 + n), *prev_h = idx + n, *prev_o = prev_h + n;
    const int pick_h = k_h > 0 && n_hr > k_h, pick_o = k_o > 0 && n_or > k_o;
    memset(on, 1, (size_t)(n0 * nq));
    for (int64_t i = 0; pick_h && i < n_hr; ++i)
        memset(on + hr[i] * nq, 0, (size_t)nq);
    for (int64_t i = 0; pick_o && i < n_or; ++i)
        memset(on + orow[i] * nq, 0, (size_t)nq);
    for (int64_t q = 0; q < nq; ++q) {
        const double px = poses[3 * (p0 + q)], py = poses[3 * (p0 + q) + 1];
        if (pick_h)
            keep_nearest(hr, n_hr, k_h, px, py, geom, on, nq, q, d2, idx, prev_h, q > 0);
        if (pick_o)
            keep_nearest(orow, n_or, k_o, px, py, geom, on, nq, q, d2, idx, prev_o, q > 0);
        for (int64_t i = 0; i < n_ir; ++i)
            on[ir[3 * i] * nq + q] = on[ir[3 * i + 1] * nq + q] & on[ir[3 * i + 2] * nq + q];
    }
}

/* Bytes of forward()'s workspace for the selection (after the trig doubles): the
 * switches of a block, rounded to 8 bytes, the (row, pose) pairs that are on (int32, a
 * block's at most) and where each row's start (n0 + 1), then, 8-byte aligned, per row of
 * the larger kind, a distance, an index and the previous pose's choice of each kind. */
static int64_t select_bytes(const int64_t *sel, int64_t n0, int64_t block)
{
    if (sel == NULL)
        return 0;
    const int64_t n = sel[2] > sel[3] ? sel[2] : sel[3];
    return (n0 * block + 7) / 8 * 8 + 4 * (n0 * block + n0 + 1) + 8 + 32 * n;
}

/* ------------------------------------------------------------ whole forward pass
 *
 * forward() (gat_forward.h) runs every layer for a range of poses in one call.
 * It is compiled once per x86-64 level with vectors of that level's width and
 * picked once, at import, from what the CPU supports; other CPUs and compilers
 * get the 4-float (SSE2 / NEON) build.
 */
enum { ROW_CONST = 0, ROW_ENTITY = 1, ROW_POINT_ANGLE = 2, ROW_ROOM = 3 };
enum { LAYER_META = 17 }; /* int64s per layer in `meta`, see forward() */

/* Floats between the rows of zc in an h-space layer (gat_forward.h, hspace_layer): the
 * self-loop rows' zpad columns, and the last head's upad from (H - 1) C, rounded to 8. */
static inline int64_t hspace_stride(int64_t heads, int64_t units, int64_t zpad, int64_t upad)
{
    const int64_t last = ((heads - 1) * units + upad + 7) / 8 * 8;
    return last > zpad ? last : zpad;
}

typedef void (*forward_fn)(const double *restrict, int64_t, float *restrict, int64_t,
                           const int64_t *restrict, const float *restrict,
                           const float *restrict, const int64_t *restrict,
                           const int64_t *restrict, const double *restrict,
                           const double *restrict, int64_t, int64_t, float *restrict,
                           int64_t, int64_t, int64_t, int64_t, const int64_t *restrict);

/* Lanes (i0..i7) of the 16 lanes of two 8-float vectors a, b (b's are 8..15). */
#if defined(__clang__)
#define SHUFFLE8(a, b, i0, i1, i2, i3, i4, i5, i6, i7) \
    __builtin_shufflevector(a, b, i0, i1, i2, i3, i4, i5, i6, i7)
#else
typedef int32_t shuffle8_mask __attribute__((vector_size(32)));
#define SHUFFLE8(a, b, i0, i1, i2, i3, i4, i5, i6, i7) \
    __builtin_shuffle(a, b, (shuffle8_mask){i0, i1, i2, i3, i4, i5, i6, i7})
#endif

/* The narrower builds may compute both sides of the ELU's and the softmax's selects
 * (no-trapping-math; the kernel never reads floating-point exception flags): without
 * AVX-512's masks those loops do not vectorise otherwise, which left AVX2 1.5-2x
 * behind. The AVX-512 build keeps the default: it vectorises them with masks. */
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC push_options
#pragma GCC optimize("no-trapping-math")
#endif
#define VL 4
#define TILE_ROWS(nv) 2
#define PANEL_VECS 4
#define FN(name) name##_base
#include "gat_forward.h"
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC pop_options
#endif

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define FORWARD_LEVELS 1
#pragma GCC push_options
#pragma GCC target("avx2,fma")
#pragma GCC optimize("no-trapping-math")
/* 16 vector registers: 4 rows of 2 or 3 vectors, 8 rows of one (8 accumulators at
 * least, which two FMA pipes of 4 cycles' latency keep busy) */
#define VL 8
#define TILE_ROWS(nv) ((nv) == 1 ? 8 : 4)
#define PANEL_VECS 2
#define FN(name) name##_avx2
#include "gat_forward.h"
#pragma GCC pop_options

#pragma GCC push_options
#pragma GCC target("avx512f,avx512vl,avx512bw,avx512dq,avx2,fma")
#define VL 16
#define TILE_ROWS(nv) 4
#define PANEL_VECS 4
#define FN(name) name##_avx512
#include "gat_forward.h"
#pragma GCC pop_options
#endif

/* The builds of forward() this CPU runs, widest first; levels[current] is in use. */
static struct {
    const char *name;
    forward_fn fn;
    int64_t lanes; /* floats per vector */
} levels[3];
static int n_levels = 0, current = 0;

static void pick_forward(void)
{
    n_levels = 0;
#if defined(FORWARD_LEVELS)
    __builtin_cpu_init();
    const int avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    if (avx2 && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl")
        && __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512dq")) {
        levels[n_levels].name = "avx512";
        levels[n_levels].lanes = 16;
        levels[n_levels++].fn = forward_avx512;
    }
    if (avx2) {
        levels[n_levels].name = "avx2";
        levels[n_levels].lanes = 8;
        levels[n_levels++].fn = forward_avx2;
    }
#endif
    levels[n_levels].name = "base";
    levels[n_levels].lanes = 4;
    levels[n_levels++].fn = forward_base;
    current = 0;
}

static PyObject *py_forward_level(PyObject *self, PyObject *args)
{
    (void)self;
    (void)args;
    return PyUnicode_FromString(levels[current].name);
}

/* The width the packed rows are whole multiples of: the vector of the build in use (the
 * widest this CPU runs unless set_forward_level picked another), which every narrower
 * build divides. Weights packed after set_forward_level("avx2") are those of an AVX2 CPU
 * (sngnn bench --kernel-level: what such a CPU computes); a wider build refuses them. */
static PyObject *py_pad_floats(PyObject *self, PyObject *args)
{
    (void)self;
    (void)args;
    return PyLong_FromLongLong((long long)levels[current].lanes);
}

static PyObject *py_forward_levels(PyObject *self, PyObject *args)
{
    (void)self;
    (void)args;
    PyObject *names = PyList_New(n_levels);
    if (names == NULL)
        return NULL;
    for (int i = 0; i < n_levels; ++i) {
        PyObject *name = PyUnicode_FromString(levels[i].name);
        if (name == NULL) {
            Py_DECREF(names);
            return NULL;
        }
        PyList_SET_ITEM(names, i, name);
    }
    return names;
}

static PyObject *py_set_forward_level(PyObject *self, PyObject *args)
{
    (void)self;
    const char *name;
    if (!PyArg_ParseTuple(args, "s", &name))
        return NULL;
    for (int i = 0; i < n_levels; ++i)
        if (strcmp(levels[i].name, name) == 0) {
            current = i;
            Py_RETURN_NONE;
        }
    PyErr_Format(PyExc_ValueError, "forward level '%s' is not available here", name);
    return NULL;
}

static PyObject *py_forward(PyObject *self, PyObject *args)
{
    (void)self;
    unsigned long long poses, out, meta, alphas, pool, graph, rmeta, geom, humans, ws, sel;
    Py_ssize_t n_poses, n_layers, n_h, block, ws_floats, max_zpad, max_hc;
    if (!PyArg_ParseTuple(args, "KnKnKKKKKKKnnKnnnK", &poses, &n_poses, &out, &n_layers, &meta,
                          &alphas, &pool, &graph, &rmeta, &geom, &humans, &n_h, &block, &ws,
                          &ws_floats, &max_zpad, &max_hc, &sel))
        return NULL;
    const int64_t *sl = (const int64_t *)(uintptr_t)sel; /* NULL: every row always on */
    const int64_t *m = (const int64_t *)(uintptr_t)meta;
    if (n_poses < 0 || n_layers < 1 || n_h < 0 || block < 1 || block > 4096) {
        PyErr_SetString(PyExc_ValueError, "forward: inconsistent sizes");
        return NULL;
    }
    int64_t max_h = 1, max_deg = 1, hc_prev = 0;
    for (Py_ssize_t l = 0; l < n_layers; ++l) {
        const int64_t *lm = m + LAYER_META * l;
        const int64_t hc = lm[2] * lm[3], c8 = (lm[3] + 7) / 8 * 8;
        const int hs = lm[13] != 0; /* h-space: upad whole vectors, a unit's at least */
        if (lm[0] < 1 || lm[1] < 1 || lm[1] > lm[0] || lm[2] < 1 || lm[3] < 1
            || lm[5] % levels[current].lanes || lm[5] < hc || lm[5] < hc - lm[3] + c8
            || lm[5] > max_zpad || hc > max_hc || lm[6] < ACT_NONE || lm[6] > ACT_RELU
            || lm[11] < 1 || lm[12] < 0
            || (l > 0 && (lm[4] != hc_prev || lm[0] > m[LAYER_META * (l - 1) + 1]))
            || lm[0] > m[0]
            || (hs && (l == 0 || sl != NULL || lm[13] < lm[3] || lm[13] % levels[current].lanes
                       || lm[4] % 8 || lm[14] < 0 || lm[15] < 0 || lm[16] < 0
                       || hspace_stride(lm[2], lm[3], lm[5], lm[13]) > max_zpad))) {
            PyErr_Format(PyExc_ValueError, "forward: inconsistent sizes of layer %zd", l);
            return NULL;
        }
        max_h = lm[2] > max_h ? lm[2] : max_h;
        max_deg = lm[11] > max_deg ? lm[11] : max_deg;
        hc_prev = hc;
    }
    const int64_t scratch = scratch_floats(max_h, max_deg);
    if (sl != NULL && (sl[0] < 0 || sl[1] < 0 || sl[2] < n_h || sl[3] < 0 || sl[4] < 0
                       || sl[2] + sl[3] + sl[4] > m[0])) {
        PyErr_SetString(PyExc_ValueError, "forward: inconsistent selection");
        return NULL;
    }
    /* the selection's bytes, and one float more: the doubles before it may start a float in */
    const int64_t extra = sl != NULL ? (select_bytes(sl, m[0], block) + 3) / 4 + 1 : 0;
    const int64_t logits = m[0] * 2 * max_h * ((block + 7) / 8 * 8);
    const int64_t need = m[0] * block * (max_zpad + max_hc) + logits + block * max_h * max_hc
                         + scratch + 4 * block + 1 + extra;
    if (ws_floats < need) {
        PyErr_Format(PyExc_ValueError, "forward: workspace of %zd floats, %lld needed",
                     ws_floats, (long long)need);
        return NULL;
    }
    const forward_fn run = levels[current].fn; /* with the GIL held: set_forward_level */
    Py_BEGIN_ALLOW_THREADS
    run((const double *)(uintptr_t)poses, n_poses, (float *)(uintptr_t)out, n_layers, m,
        (const float *)(uintptr_t)alphas, (const float *)(uintptr_t)pool,
        (const int64_t *)(uintptr_t)graph, (const int64_t *)(uintptr_t)rmeta,
        (const double *)(uintptr_t)geom, (const double *)(uintptr_t)humans, n_h, block,
        (float *)(uintptr_t)ws, max_zpad, max_hc, max_h, scratch, sl);
    Py_END_ALLOW_THREADS
    Py_RETURN_NONE;
}

static PyObject *py_gat_layer(PyObject *self, PyObject *args)
{
    (void)self;
    unsigned long long zc, out, indptr, indices;
    Py_ssize_t n_poses, stride, heads, units, n_out, max_degree;
    float alpha;
    int act;
    if (!PyArg_ParseTuple(args, "KnnnnKnKKnfi", &zc, &n_poses, &stride, &heads, &units, &out,
                          &n_out, &indptr, &indices, &max_degree, &alpha, &act))
        return NULL;
    if (n_poses < 0 || heads < 1 || units < 1 || n_out < 0 || max_degree < 1
        || stride < heads * units + 2 * heads || act < ACT_NONE || act > ACT_RELU) {
        PyErr_SetString(PyExc_ValueError, "gat_layer: inconsistent sizes");
        return NULL;
    }
    const int64_t *ip = (const int64_t *)(uintptr_t)indptr;
    const int64_t *ix = (const int64_t *)(uintptr_t)indices;
    int64_t n_in = n_out; /* the rows of zc: every in-neighbour's */
    for (int64_t i = 0; i < (n_out > 0 ? ip[n_out] : 0); ++i)
        n_in = ix[i] >= n_in ? ix[i] + 1 : n_in;
    const size_t n_work = (size_t)scratch_floats(heads, max_degree);
    float *work = malloc((n_work + (size_t)(n_in * 2 * heads * n_poses)) * sizeof(float));
    if (work == NULL)
        return PyErr_NoMemory();
    Py_BEGIN_ALLOW_THREADS
    gat_layer((const float *)(uintptr_t)zc, n_poses, stride, heads, units, (float *)(uintptr_t)out,
              n_out, ip, ix, alpha, act, work, n_in, work + n_work);
    Py_END_ALLOW_THREADS
    free(work);
    Py_RETURN_NONE;
}

/* Which of the compiled variants of gat_layer this CPU runs (for reports). */
static PyObject *py_isa(PyObject *self, PyObject *args)
{
    (void)self;
    (void)args;
#if defined(ISA_LEVELS)
    __builtin_cpu_init();
    if (__builtin_cpu_supports("x86-64-v4"))
        return PyUnicode_FromString("x86-64-v4");
    if (__builtin_cpu_supports("x86-64-v3"))
        return PyUnicode_FromString("x86-64-v3");
#elif defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && defined(__linux__)
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx512f"))
        return PyUnicode_FromString("avx512f");
    if (__builtin_cpu_supports("avx2"))
        return PyUnicode_FromString("avx2");
#endif
    return PyUnicode_FromString("baseline");
}

static PyMethodDef methods[] = {
    {"isa", py_isa, METH_NOARGS, "The instruction set of the gat_layer variant in use."},
    {"forward_level", py_forward_level, METH_NOARGS,
     "The build of forward() in use: 'avx512', 'avx2' or 'base' (4-float vectors)."},
    {"forward_levels", py_forward_levels, METH_NOARGS,
     "The builds of forward() this CPU can run, widest first."},
    {"pad_floats", py_pad_floats, METH_NOARGS,
     "The width in floats that forward()'s packed rows must be whole multiples of (the\n"
     "vector of the build in use, by default the widest this CPU runs: every build it\n"
     "runs reads them)."},
    {"set_forward_level", py_set_forward_level, METH_VARARGS,
     "set_forward_level(name): run that build of forward() from now on (for tests and\n"
     "benchmarks; ValueError if this CPU or build lacks it)."},
    {"forward", py_forward, METH_VARARGS,
     "forward(poses, n_poses, out, n_layers, meta, alphas, pool, graph, rmeta, geom, humans,"
     " n_h, block, ws, ws_floats, max_zpad, max_hc, sel)\n\n"
     "The network's raw robot output for n_poses poses, features and every layer in one\n"
     "call (see forward() in sngnn_ros/csrc/gat_forward.h for the layouts; sel 0: every\n"
     "row at every pose, else the nearest entities per pose, see select_rows)."},
    {"gat_layer", py_gat_layer, METH_VARARGS,
     "gat_layer(zc, n_poses, stride, heads, units, out, n_out, indptr, indices, max_degree,"
     " alpha, act)\n\n"
     "One GAT layer's attention, aggregation and activation over node-major float32\n"
     "buffers given by address (see sngnn_ros/csrc/gat_kernel.c). act: 0 none, 1 ELU, 2 ReLU."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_gat_kernel",
    "Fused GAT attention/aggregation/activation for sngnn_ros.core.engine.", -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__gat_kernel(void)
{
    pick_forward();
    return PyModule_Create(&module);
}
