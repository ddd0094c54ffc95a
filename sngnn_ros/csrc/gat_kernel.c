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
 * arguments it gets), so the loops vectorise; on x86-64 the hot functions are
 * compiled for x86-64-v4 (AVX-512), x86-64-v3 (AVX2 with FMA) and baseline and
 * picked at load time. setup.py compiles with -ffp-contract=fast, so that the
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
static inline float round_nearest(float x)
{
    const float magic = 12582912.0f;
    return (x + magic) - magic;
}

/* For x <= 0 (larger x is not passed): exp(r) - 1 with x = n ln2 + r, |r| <= ln2/2,
 * and *scale = 2^n, so that exp(x) = 2^n (exp(r) - 1) + 2^n. Below -87 it is
 * clamped (exp(-87) ~ 1.6e-38: nothing a float sum notices). */
static inline float expm1_reduced(float x, float *scale)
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
static inline float exp_nonpos(float x)
{
    float scale;
    float em1 = expm1_reduced(x, &scale);
    return scale * em1 + scale;
}

/* exp(x) - 1 for x <= 0, accurate near 0 (the negative branch of ELU). */
static inline float expm1_nonpos(float x)
{
    float scale;
    float em1 = expm1_reduced(x, &scale);
    return scale * em1 + (scale - 1.0f);
}

static inline void activate(float *restrict v, int64_t n, int act)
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

static inline __attribute__((always_inline)) void
gat_layer_body(const float *restrict zc, int64_t n_poses, int64_t stride, int64_t heads,
               int64_t units, float *restrict out, int64_t n_out,
               const int64_t *restrict indptr, const int64_t *restrict indices, float alpha,
               int act, float *restrict work)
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
                memcpy(o + p * hc, z + p * stride, (size_t)hc * sizeof(float));
                activate(o + p * hc, hc, act);
            }
            continue;
        }
        /* Poses in blocks of BLOCK: the logits and their exps are laid out along the
         * block's poses (work[(h * k + j) * BLOCK + q]) so that the exps vectorise.
         * The logits are read neighbour by neighbour, all heads at once, so that each
         * neighbour's records in the block are walked once. */
        const float *a_src0 = zc + hc, *a_dst0 = zc + r * row + hc + heads;
        float *m = work + heads * k * BLOCK, *sum = m + BLOCK, *ad = sum + BLOCK;
        for (int64_t p0 = 0; p0 < n_poses; p0 += BLOCK) {
            const int64_t nq = n_poses - p0 < BLOCK ? n_poses - p0 : BLOCK;
            for (int64_t q = 0; q < nq; ++q)
                for (int64_t h = 0; h < heads; ++h)
                    ad[h * BLOCK + q] = a_dst0[(p0 + q) * stride + h];
            for (int64_t j = 0; j < k; ++j) {
                const float *as = a_src0 + nbr[j] * row + p0 * stride;
                for (int64_t q = 0; q < nq; ++q)
                    for (int64_t h = 0; h < heads; ++h) {
                        float e = as[q * stride + h] + ad[h * BLOCK + q];
                        work[(h * k + j) * BLOCK + q] = e > 0.0f ? e : alpha * e;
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
                for (int64_t j = 0; j < k; ++j) {
                    float *w = wh + j * BLOCK;
                    for (int64_t q = 0; q < nq; ++q) {
                        w[q] = exp_nonpos(w[q] - m[q]);
                        sum[q] += w[q];
                    }
                }
                for (int64_t q = 0; q < nq; ++q)
                    sum[q] = 1.0f / sum[q];
                for (int64_t j = 0; j < k; ++j)
                    for (int64_t q = 0; q < nq; ++q)
                        wh[j * BLOCK + q] *= sum[q];
            }
            /* out = sum_j alpha_j z_j: neighbour by neighbour over the block's poses, so
             * each neighbour's rows are read once, front to back, into accumulators that
             * stay in L1 (a high in-degree row, like the robot's in a crowd, reads
             * hundreds of neighbours: pose by pose that was a strided walk over all of
             * them). Per output value the sum runs over j in the same order as before. */
            float *ob = o + p0 * hc;
            for (int64_t j = 0; j < k; ++j) {
                const float *zb = zc + nbr[j] * row + p0 * stride;
                for (int64_t q = 0; q < nq; ++q) {
                    const float *zq = zb + q * stride;
                    float *oq = ob + q * hc;
                    for (int64_t h = 0; h < heads; ++h) {
                        const float wj = work[(h * k + j) * BLOCK + q];
                        const float *zh = zq + h * units;
                        float *oh = oq + h * units;
                        if (j == 0)
                            for (int64_t c = 0; c < units; ++c)
                                oh[c] = wj * zh[c];
                        else
                            for (int64_t c = 0; c < units; ++c)
                                oh[c] += wj * zh[c];
                    }
                }
            }
            activate(ob, nq * hc, act);
        }
    }
}

/* Floats of gat_layer's scratch: a block's attention weights (heads x in-degree), its
 * maxima and sums, and its a_dst per head. */
static int64_t scratch_floats(int64_t heads, int64_t max_degree)
{
    return (heads * max_degree + 2 + heads) * BLOCK;
}

MULTIVERSION
static void gat_layer(const float *restrict zc, int64_t n_poses, int64_t stride, int64_t heads,
                      int64_t units, float *restrict out, int64_t n_out,
                      const int64_t *restrict indptr, const int64_t *restrict indices,
                      float alpha, int act, float *restrict work)
{
    gat_layer_body(zc, n_poses, stride, heads, units, out, n_out, indptr, indices, alpha, act,
                   work);
}

/* ------------------------------------------------------------ whole forward pass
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
 * (k_in x spad) and its bias (spad), spad = S rounded up to 16 floats with zero
 * columns, so each output row is whole 16-float vectors; zc rows have stride
 * spad, which gat_layer accepts like any stride >= H*C + 2H.
 */
typedef float v16 __attribute__((vector_size(64)));
typedef float v16u __attribute__((vector_size(64), aligned(4)));

enum { ROW_CONST = 0, ROW_ENTITY = 1, ROW_POINT_ANGLE = 2, ROW_ROOM = 3 };
enum { LAYER_META = 12 }; /* int64s per layer in `meta`, see forward() */

/* o[m][0:16 nv] = b + sum_k x[m][k] w[k][:], for NR (<= 4) rows and NV (<= 4) vectors. */
static inline __attribute__((always_inline)) void
gemm_tile(const float *restrict x, int64_t ldx, int64_t kdim, const float *restrict w,
          int64_t ldw, const float *restrict b, float *restrict o, int64_t ldo, const int nr,
          const int nv)
{
    v16 acc[4][4];
    for (int r = 0; r < nr; ++r)
        for (int v = 0; v < nv; ++v)
            acc[r][v] = *(const v16u *)(b + 16 * v);
    for (int64_t k = 0; k < kdim; ++k) {
        v16 wv[4];
        for (int v = 0; v < nv; ++v)
            wv[v] = *(const v16u *)(w + k * ldw + 16 * v);
        for (int r = 0; r < nr; ++r) {
            const float xs = x[r * ldx + k];
            for (int v = 0; v < nv; ++v)
                acc[r][v] += xs * wv[v];
        }
    }
    for (int r = 0; r < nr; ++r)
        for (int v = 0; v < nv; ++v)
            *(v16u *)(o + r * ldo + 16 * v) = acc[r][v];
}

#define GEMM_PANEL(NV)                                                                    \
    do {                                                                                   \
        int64_t m0 = 0;                                                                    \
        for (; m0 + 4 <= m; m0 += 4)                                                       \
            gemm_tile(x + m0 * kdim, kdim, kdim, w + c0, spad, b + c0, o + m0 * spad + c0, \
                      spad, 4, NV);                                                        \
        for (; m0 < m; ++m0)                                                               \
            gemm_tile(x + m0 * kdim, kdim, kdim, w + c0, spad, b + c0, o + m0 * spad + c0, \
                      spad, 1, NV);                                                        \
    } while (0)

/* o (m x spad) = x (m x kdim) @ w (kdim x spad) + b, in panels of up to 64 columns. */
static inline __attribute__((always_inline)) void
gemm(const float *restrict x, int64_t m, int64_t kdim, const float *restrict w,
     const float *restrict b, int64_t spad, float *restrict o)
{
    for (int64_t c0 = 0; c0 < spad; c0 += 64) {
        const int64_t nv = (spad - c0) / 16 < 4 ? (spad - c0) / 16 : 4;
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
first_layer(const double *restrict poses, int64_t p0, int64_t nq, int64_t n_rows,
            const int64_t *restrict rmeta, const double *restrict geom,
            const double *restrict humans, int64_t n_h, const float *restrict pool,
            int64_t spad, float *restrict zc, double *restrict trig)
{
    double *cy = trig, *sy = trig + nq;
    for (int64_t q = 0; q < nq; ++q) {
        cy[q] = cos(poses[3 * (p0 + q) + 2]);
        sy[q] = sin(poses[3 * (p0 + q) + 2]);
    }
    const int64_t nvec = spad / 16;
    for (int64_t r = 0; r < n_rows; ++r) {
        const int64_t kind = rmeta[3 * r];
        const float *w = pool + rmeta[3 * r + 1], *c = pool + rmeta[3 * r + 2];
        const double gx = geom[4 * r], gy = geom[4 * r + 1];
        const double gs = geom[4 * r + 2], gc = geom[4 * r + 3];
        for (int64_t q = 0; q < nq; ++q) {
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
                double best = 0.0;
                for (int64_t i = 0; i < n_h; ++i) {
                    const double dx = humans[2 * i] - px, dy = humans[2 * i + 1] - py;
                    const double d = sqrt(dx * dx + dy * dy);
                    best = i == 0 || d < best ? d : best;
                }
                f[nf++] = (float)best;
                f[nf++] = (float)n_h;
            }
            float *o = zc + (r * nq + q) * spad;
            for (int64_t v = 0; v < nvec; ++v) {
                v16 acc = *(const v16u *)(c + 16 * v);
                for (int i = 0; i < nf; ++i)
                    acc += f[i] * *(const v16u *)(w + i * spad + 16 * v);
                *(v16u *)(o + 16 * v) = acc;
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
 * (one float more, to align them). */
MULTIVERSION
static void forward(const double *restrict poses, int64_t n_poses, float *restrict out,
                    int64_t n_layers, const int64_t *restrict meta,
                    const float *restrict alphas, const float *restrict pool,
                    const int64_t *restrict graph, const int64_t *restrict rmeta,
                    const double *restrict geom, const double *restrict humans, int64_t n_h,
                    int64_t block, float *restrict ws, int64_t max_spad, int64_t max_hc,
                    int64_t scratch)
{
    const int64_t n0 = meta[0];
    float *zc = ws, *h = ws + n0 * block * max_spad;
    float *work = h + n0 * block * max_hc;
    const int64_t off = (int64_t)(work - ws) + scratch;
    double *trig = (double *)(ws + off + (off & 1)); /* 8-byte aligned */
    for (int64_t p0 = 0; p0 < n_poses; p0 += block) {
        const int64_t nq = n_poses - p0 < block ? n_poses - p0 : block;
        int64_t hc_prev = 0;
        for (int64_t l = 0; l < n_layers; ++l) {
            const int64_t *lm = meta + LAYER_META * l;
            const int64_t n_in = lm[0], n_out = lm[1], heads = lm[2], units = lm[3];
            const int64_t spad = lm[5], act = lm[6];
            if (l == 0)
                first_layer(poses, p0, nq, n_in, rmeta, geom, humans, n_h, pool, spad, zc,
                            trig);
            else
                gemm(h, n_in * nq, hc_prev, pool + lm[7], pool + lm[8], spad, zc);
            gat_layer_body(zc, nq, spad, heads, units, h, n_out, graph + lm[9], graph + lm[10],
                           alphas[l], (int)act, work);
            hc_prev = heads * units;
        }
        for (int64_t q = 0; q < nq; ++q)
            out[p0 + q] = h[q * hc_prev]; /* row 0 (the robot), first unit */
    }
}

static PyObject *py_forward(PyObject *self, PyObject *args)
{
    (void)self;
    unsigned long long poses, out, meta, alphas, pool, graph, rmeta, geom, humans, ws;
    Py_ssize_t n_poses, n_layers, n_h, block, ws_floats, max_spad, max_hc;
    if (!PyArg_ParseTuple(args, "KnKnKKKKKKKnnKnnn", &poses, &n_poses, &out, &n_layers, &meta,
                          &alphas, &pool, &graph, &rmeta, &geom, &humans, &n_h, &block, &ws,
                          &ws_floats, &max_spad, &max_hc))
        return NULL;
    const int64_t *m = (const int64_t *)(uintptr_t)meta;
    if (n_poses < 0 || n_layers < 1 || n_h < 0 || block < 1 || block > 4096) {
        PyErr_SetString(PyExc_ValueError, "forward: inconsistent sizes");
        return NULL;
    }
    int64_t max_h = 1, max_deg = 1, hc_prev = 0;
    for (Py_ssize_t l = 0; l < n_layers; ++l) {
        const int64_t *lm = m + LAYER_META * l;
        const int64_t hc = lm[2] * lm[3];
        if (lm[0] < 1 || lm[1] < 1 || lm[1] > lm[0] || lm[2] < 1 || lm[3] < 1 || lm[5] % 16
            || lm[5] < hc + 2 * lm[2] || lm[5] > max_spad || hc > max_hc || lm[6] < ACT_NONE
            || lm[6] > ACT_RELU || lm[11] < 1 || (l > 0 && (lm[4] != hc_prev || lm[0] > m[
            LAYER_META * (l - 1) + 1])) || lm[0] > m[0]) {
            PyErr_Format(PyExc_ValueError, "forward: inconsistent sizes of layer %zd", l);
            return NULL;
        }
        max_h = lm[2] > max_h ? lm[2] : max_h;
        max_deg = lm[11] > max_deg ? lm[11] : max_deg;
        hc_prev = hc;
    }
    const int64_t scratch = scratch_floats(max_h, max_deg);
    const int64_t need = m[0] * block * (max_spad + max_hc) + scratch + 4 * block + 1;
    if (ws_floats < need) {
        PyErr_Format(PyExc_ValueError, "forward: workspace of %zd floats, %lld needed",
                     ws_floats, (long long)need);
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS
    forward((const double *)(uintptr_t)poses, n_poses, (float *)(uintptr_t)out, n_layers, m,
            (const float *)(uintptr_t)alphas, (const float *)(uintptr_t)pool,
            (const int64_t *)(uintptr_t)graph, (const int64_t *)(uintptr_t)rmeta,
            (const double *)(uintptr_t)geom, (const double *)(uintptr_t)humans, n_h, block,
            (float *)(uintptr_t)ws, max_spad, max_hc, scratch);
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
    float *work = malloc((size_t)scratch_floats(heads, max_degree) * sizeof(float));
    if (work == NULL)
        return PyErr_NoMemory();
    Py_BEGIN_ALLOW_THREADS
    gat_layer((const float *)(uintptr_t)zc, n_poses, stride, heads, units, (float *)(uintptr_t)out,
              n_out, (const int64_t *)(uintptr_t)indptr, (const int64_t *)(uintptr_t)indices,
              alpha, act, work);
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
    {"forward", py_forward, METH_VARARGS,
     "forward(poses, n_poses, out, n_layers, meta, alphas, pool, graph, rmeta, geom, humans,"
     " n_h, block, ws, ws_floats, max_spad, max_hc)\n\n"
     "The network's raw robot output for n_poses poses, features and every layer in one\n"
     "call (see forward() in sngnn_ros/csrc/gat_kernel.c for the layouts)."},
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

PyMODINIT_FUNC PyInit__gat_kernel(void) { return PyModule_Create(&module); }
