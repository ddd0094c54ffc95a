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
 * arguments it gets), so the loops vectorise; on x86-64 the hot function is
 * compiled for AVX-512, AVX2 and baseline and picked at load time.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && defined(__linux__)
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

MULTIVERSION
static void gat_layer(const float *restrict zc, int64_t n_poses, int64_t stride, int64_t heads,
                      int64_t units, float *restrict out, int64_t n_out,
                      const int64_t *restrict indptr, const int64_t *restrict indices,
                      float alpha, int act, float *restrict work)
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
         * block's poses (work[(h * k + j) * BLOCK + q]) so that the exps vectorise. */
        const float *a_src0 = zc + hc, *a_dst0 = zc + r * row + hc + heads;
        float *m = work + heads * k * BLOCK, *sum = m + BLOCK;
        for (int64_t p0 = 0; p0 < n_poses; p0 += BLOCK) {
            const int64_t nq = n_poses - p0 < BLOCK ? n_poses - p0 : BLOCK;
            for (int64_t h = 0; h < heads; ++h) {
                float *wh = work + h * k * BLOCK;
                for (int64_t j = 0; j < k; ++j) {
                    const float *as = a_src0 + nbr[j] * row + p0 * stride + h;
                    const float *ad = a_dst0 + p0 * stride + h;
                    float *w = wh + j * BLOCK;
                    for (int64_t q = 0; q < nq; ++q) {
                        float e = as[q * stride] + ad[q * stride];
                        w[q] = e > 0.0f ? e : alpha * e;
                    }
                }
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
            /* out = sum_j alpha_j z_j, head by head, then the activation */
            for (int64_t q = 0; q < nq; ++q) {
                const int64_t p = p0 + q;
                float *op = o + p * hc;
                for (int64_t h = 0; h < heads; ++h) {
                    const float *wh = work + h * k * BLOCK + q;
                    float *oh = op + h * units;
                    const float *z0 = zc + nbr[0] * row + p * stride + h * units;
                    for (int64_t c = 0; c < units; ++c)
                        oh[c] = wh[0] * z0[c];
                    for (int64_t j = 1; j < k; ++j) {
                        const float *zj = zc + nbr[j] * row + p * stride + h * units;
                        const float wj = wh[j * BLOCK];
                        for (int64_t c = 0; c < units; ++c)
                            oh[c] += wj * zj[c];
                    }
                }
                activate(op, hc, act);
            }
        }
    }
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
    /* attention weights of a block of poses, then its maxima and sums */
    float *work = malloc((size_t)(heads * max_degree + 2) * BLOCK * sizeof(float));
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
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && defined(__linux__)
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
