/* Compiled kernels of placebench's SeqSLAM: patch normalisation, SAD, contrast enhancement and
 * sequence search. Every function takes 2-D buffers (numpy arrays) whose rows may be strided,
 * releases the GIL while it computes, and works on the rows or columns it is given, so that the
 * Python side can split work between threads and tiles.
 *
 * Instruction-set paths are chosen at run time by number: 0 portable C, 1 AVX2, 2 AVX-512BW,
 * 3 NEON. All paths compute exact integers (SAD) or the same IEEE float operations in the same
 * order (everything else), so they give identical results.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "_sad_kernels.h"

enum { PATH_PORTABLE = 0, PATH_AVX2 = 1, PATH_AVX512BW = 2, PATH_NEON = 3 };

#define SEGMENT 512 /* columns enhanced together: the window's rows then stay in L1 */

/* The portable path uses 16-byte vectors: SSE2 on x86-64 and NEON on aarch64 are baseline. */
#define KATTR
#define KNAME(x) x##_portable
#define KWIDTH 4
typedef float vf_portable __attribute__((vector_size(16)));
typedef int32_t vi_portable __attribute__((vector_size(16)));
static inline __attribute__((always_inline)) vf_portable sqrt_portable(vf_portable v)
{
#if defined(__x86_64__) || defined(_M_X64)
    return (vf_portable)_mm_sqrt_ps((__m128)v);
#elif defined(__aarch64__)
    return (vf_portable)vsqrtq_f32((float32x4_t)v);
#else
    for (int l = 0; l < 4; l++)
        v[l] = sqrtf(v[l]);
    return v;
#endif
}
#define KSQRT(v) sqrt_portable(v)
#include "_float_kernels.h"
#undef KATTR
#undef KNAME
#undef KWIDTH
#undef KSQRT

#if defined(__x86_64__) || defined(_M_X64)
#define HAVE_X86_PATHS 1
#define KATTR __attribute__((target("avx2")))
#define KNAME(x) x##_avx2
#define KWIDTH 8
typedef float vf_avx2 __attribute__((vector_size(32)));
typedef int32_t vi_avx2 __attribute__((vector_size(32)));
#define KSQRT(v) ((vf_avx2)_mm256_sqrt_ps((__m256)(v)))
#include "_float_kernels.h"
#undef KATTR
#undef KNAME
#undef KWIDTH
#undef KSQRT

#if defined(__clang__)
#define KATTR __attribute__((target("avx512f,avx512bw")))
#else
#define KATTR __attribute__((target("avx512f,avx512bw,prefer-vector-width=512")))
#endif
#define KNAME(x) x##_avx512
#define KWIDTH 16
typedef float vf_avx512 __attribute__((vector_size(64)));
typedef int32_t vi_avx512 __attribute__((vector_size(64)));
#define KSQRT(v) ((vf_avx512)_mm512_sqrt_ps((__m512)(v)))
#include "_float_kernels.h"
#undef KATTR
#undef KNAME
#undef KWIDTH
#undef KSQRT
#endif

static int path_supported(int path)
{
    switch (path) {
    case PATH_PORTABLE:
        return 1;
#if defined(HAVE_X86_PATHS)
    case PATH_AVX2:
        __builtin_cpu_init();
        return __builtin_cpu_supports("avx2");
    case PATH_AVX512BW:
        __builtin_cpu_init();
        return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw");
#endif
#if defined(__aarch64__)
    case PATH_NEON:
        return 1;
#endif
    default:
        return 0;
    }
}

/* A 2-D buffer with unit stride along its rows. */
typedef struct {
    Py_buffer view;
    char *data;
    Py_ssize_t rows, cols, ld; /* ld in elements */
} Matrix;

static int matrix_get(PyObject *obj, Matrix *m, Py_ssize_t itemsize, int writable, const char *name)
{
    int flags = PyBUF_STRIDES | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, &m->view, flags) < 0)
        return -1;
    Py_buffer *v = &m->view;
    if (v->itemsize != itemsize || v->ndim != 2 || v->strides[1] != itemsize || v->strides[0] % itemsize != 0 ||
        v->strides[0] < 0) {
        PyErr_Format(PyExc_ValueError, "%s must be a 2-D array of %zd-byte items with contiguous rows", name,
                     itemsize);
        PyBuffer_Release(v);
        return -1;
    }
    m->data = (char *)v->buf;
    m->rows = v->shape[0];
    m->cols = v->shape[1];
    m->ld = v->shape[0] > 1 ? v->strides[0] / itemsize : v->shape[1];
    return 0;
}

static int vector_get(PyObject *obj, Py_buffer *view, Py_ssize_t itemsize, Py_ssize_t length, const char *name)
{
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0)
        return -1;
    if (view->itemsize != itemsize || view->len != length * itemsize) {
        PyErr_Format(PyExc_ValueError, "%s must hold %zd items of %zd bytes", name, length, itemsize);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

static int check_path(int path)
{
    if (!path_supported(path)) {
        PyErr_Format(PyExc_ValueError, "kernel path %d is not available on this machine", path);
        return -1;
    }
    return 0;
}

static sad_kernel sad_for(int path)
{
#if defined(HAVE_X86_PATHS)
    if (path == PATH_AVX512BW)
        return sad_avx512;
    if (path == PATH_AVX2)
        return sad_avx2;
#endif
#if defined(__aarch64__)
    if (path == PATH_NEON)
        return sad_neon;
#endif
    return sad_scalar;
}

/* sad(path, a, b, out, divisor): out[i, j] = SAD(a[i], b[j]) / divisor. */
static PyObject *py_sad(PyObject *self, PyObject *args)
{
    int path;
    PyObject *a_obj, *b_obj, *out_obj;
    float divisor;
    if (!PyArg_ParseTuple(args, "iOOOf", &path, &a_obj, &b_obj, &out_obj, &divisor) || check_path(path) < 0)
        return NULL;
    Matrix a, b, out;
    if (matrix_get(a_obj, &a, 1, 0, "a") < 0)
        return NULL;
    if (matrix_get(b_obj, &b, 1, 0, "b") < 0) {
        PyBuffer_Release(&a.view);
        return NULL;
    }
    if (matrix_get(out_obj, &out, 4, 1, "out") < 0) {
        PyBuffer_Release(&a.view);
        PyBuffer_Release(&b.view);
        return NULL;
    }
    PyObject *result = NULL;
    if (a.cols != b.cols || out.rows != a.rows || out.cols != b.rows) {
        PyErr_SetString(PyExc_ValueError, "sad: shapes do not agree");
    } else {
        sad_kernel kernel = sad_for(path);
        Py_BEGIN_ALLOW_THREADS
        kernel((const uint8_t *)a.data, a.ld, a.rows, (const uint8_t *)b.data, b.ld, b.rows, a.cols,
               (float *)out.data, out.ld, divisor);
        Py_END_ALLOW_THREADS
        result = Py_NewRef(Py_None);
    }
    PyBuffer_Release(&a.view);
    PyBuffer_Release(&b.view);
    PyBuffer_Release(&out.view);
    return result;
}

#if defined(HAVE_X86_PATHS)
#define PB_PICK(name, path) \
    ((path) == PATH_AVX512BW ? name##_avx512 : (path) == PATH_AVX2 ? name##_avx2 : name##_portable)
#else
#define PB_PICK(name, path) name##_portable
#endif

typedef void (*patch_kernel)(const uint8_t *, uint8_t *, ptrdiff_t, ptrdiff_t, ptrdiff_t, double, double *, double *,
                             double *, int32_t *);

/* patch_normalise(path, src, dst, height, width, patch, flat_to_127): rows are flattened images. */
static PyObject *py_patch_normalise(PyObject *self, PyObject *args)
{
    int path;
    PyObject *src_obj, *dst_obj;
    Py_ssize_t height, width, patch;
    int flat;
    if (!PyArg_ParseTuple(args, "iOOnnnp", &path, &src_obj, &dst_obj, &height, &width, &patch, &flat) ||
        check_path(path) < 0)
        return NULL;
    Matrix src, dst;
    if (matrix_get(src_obj, &src, 1, 0, "src") < 0)
        return NULL;
    if (matrix_get(dst_obj, &dst, 1, 1, "dst") < 0) {
        PyBuffer_Release(&src.view);
        return NULL;
    }
    PyObject *result = NULL;
    if (src.rows != dst.rows || src.cols != height * width || dst.cols != height * width || patch < 1) {
        PyErr_SetString(PyExc_ValueError, "patch_normalise: shapes do not agree");
    } else {
        double *scratch = malloc(sizeof(double) * 4 * (size_t)(width > 0 ? width : 1));
        if (!scratch) {
            PyErr_NoMemory();
        } else {
            patch_kernel kernel = PB_PICK(patch_normalise_image, path);
            Py_BEGIN_ALLOW_THREADS
            for (Py_ssize_t i = 0; i < src.rows; i++)
                kernel((const uint8_t *)src.data + i * src.ld, (uint8_t *)dst.data + i * dst.ld, height, width, patch,
                       flat ? 127.0 : 0.0, scratch, scratch + width, scratch + 2 * width,
                       (int32_t *)(scratch + 3 * width));
            Py_END_ALLOW_THREADS
            result = Py_NewRef(Py_None);
        }
        free(scratch);
    }
    PyBuffer_Release(&src.view);
    PyBuffer_Release(&dst.view);
    return result;
}

typedef float (*enhance_block_kernel)(const float *, ptrdiff_t, ptrdiff_t, float *, ptrdiff_t, ptrdiff_t,
                                      ptrdiff_t, ptrdiff_t, ptrdiff_t, ptrdiff_t, const float **);
typedef float (*enhance_inplace_kernel)(float *, ptrdiff_t, ptrdiff_t, ptrdiff_t, ptrdiff_t, ptrdiff_t, const float **,
                                        float *);
typedef void (*subtract_kernel)(float *, ptrdiff_t, ptrdiff_t, ptrdiff_t, float);
typedef void (*search_kernel)(const float *const *, ptrdiff_t, ptrdiff_t, ptrdiff_t, const int32_t *, int, int,
                              ptrdiff_t, int64_t *, float *, float *, int32_t *, float *);


/* enhance_block(path, src, src_row0, n_total, dst, row_a, row_b, half) -> minimum of dst. */
static PyObject *py_enhance_block(PyObject *self, PyObject *args)
{
    int path;
    PyObject *src_obj, *dst_obj;
    Py_ssize_t src_row0, n_total, row_a, row_b, half;
    if (!PyArg_ParseTuple(args, "iOnnOnnn", &path, &src_obj, &src_row0, &n_total, &dst_obj, &row_a, &row_b, &half) ||
        check_path(path) < 0)
        return NULL;
    Matrix src, dst;
    if (matrix_get(src_obj, &src, 4, 0, "src") < 0)
        return NULL;
    if (matrix_get(dst_obj, &dst, 4, 1, "dst") < 0) {
        PyBuffer_Release(&src.view);
        return NULL;
    }
    PyObject *result = NULL;
    Py_ssize_t need_lo = row_a - half > 0 ? row_a - half : 0;
    Py_ssize_t need_hi = row_b - 1 + half < n_total - 1 ? row_b - 1 + half : n_total - 1;
    if (half < 0 || row_a < 0 || row_b > n_total || row_a > row_b || dst.rows != row_b - row_a ||
        dst.cols != src.cols || (row_b > row_a && (need_lo < src_row0 || need_hi >= src_row0 + src.rows))) {
        PyErr_SetString(PyExc_ValueError, "enhance_block: rows out of range");
    } else {
        const float **window = malloc(sizeof(float *) * (size_t)(2 * half + 1));
        float lowest = NAN;
        if (!window) {
            PyErr_NoMemory();
        } else {
            enhance_block_kernel kernel = PB_PICK(enhance_block, path);
            Py_BEGIN_ALLOW_THREADS
            lowest = kernel((const float *)src.data, src.ld, src_row0, (float *)dst.data, dst.ld, src.cols, n_total,
                            row_a, row_b, half, window);
            Py_END_ALLOW_THREADS
            result = PyFloat_FromDouble(lowest);
        }
        free(window);
    }
    PyBuffer_Release(&src.view);
    PyBuffer_Release(&dst.view);
    return result;
}

/* enhance_inplace(path, d, half) -> minimum; d holds all n rows of some columns. */
static PyObject *py_enhance_inplace(PyObject *self, PyObject *args)
{
    int path;
    PyObject *d_obj;
    Py_ssize_t half;
    if (!PyArg_ParseTuple(args, "iOn", &path, &d_obj, &half) || check_path(path) < 0)
        return NULL;
    Matrix d;
    if (matrix_get(d_obj, &d, 4, 1, "d") < 0)
        return NULL;
    PyObject *result = NULL;
    if (half < 0) {
        PyErr_SetString(PyExc_ValueError, "enhance_inplace: negative half window");
        PyBuffer_Release(&d.view);
        return NULL;
    }
    const float **window = malloc(sizeof(float *) * (size_t)(2 * half + 1));
    float *ring = malloc(sizeof(float) * (size_t)(half + 1) * SEGMENT);
    if (!window || !ring) {
        PyErr_NoMemory();
    } else {
        enhance_inplace_kernel kernel = PB_PICK(enhance_inplace, path);
        float lowest;
        Py_BEGIN_ALLOW_THREADS
        lowest = kernel((float *)d.data, d.ld, d.rows, d.cols, half, SEGMENT, window, ring);
        Py_END_ALLOW_THREADS
        result = PyFloat_FromDouble(lowest);
    }
    free(window);
    free(ring);
    PyBuffer_Release(&d.view);
    return result;
}

/* subtract(path, d, value): d -= value in place. */
static PyObject *py_subtract(PyObject *self, PyObject *args)
{
    int path;
    PyObject *d_obj;
    float value;
    if (!PyArg_ParseTuple(args, "iOf", &path, &d_obj, &value) || check_path(path) < 0)
        return NULL;
    Matrix d;
    if (matrix_get(d_obj, &d, 4, 1, "d") < 0)
        return NULL;
    subtract_kernel kernel = PB_PICK(subtract, path);
    Py_BEGIN_ALLOW_THREADS
    kernel((float *)d.data, d.ld, d.rows, d.cols, value);
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&d.view);
    Py_RETURN_NONE;
}

/* search(path, dd, q_begin, q_end, offsets, rwin_half, start, best, second, velocity).
 * dd: (n, w) columns of the enhanced matrix; queries are column indices of dd; offsets:
 * (velocities, ds + 1) int32. Outputs are vectors of q_end - q_begin items. */
static PyObject *py_search(PyObject *self, PyObject *args)
{
    int path;
    PyObject *dd_obj, *off_obj, *start_obj, *best_obj, *second_obj, *vel_obj;
    Py_ssize_t q_begin, q_end, rwin_half;
    if (!PyArg_ParseTuple(args, "iOnnOnOOOO", &path, &dd_obj, &q_begin, &q_end, &off_obj, &rwin_half, &start_obj,
                          &best_obj, &second_obj, &vel_obj) ||
        check_path(path) < 0)
        return NULL;
    Matrix dd, off;
    if (matrix_get(dd_obj, &dd, 4, 0, "dd") < 0)
        return NULL;
    if (matrix_get(off_obj, &off, 4, 0, "offsets") < 0) {
        PyBuffer_Release(&dd.view);
        return NULL;
    }
    Py_ssize_t count = q_end - q_begin;
    Py_buffer start, best, second, vel;
    int got = 0;
    if (count >= 0 && vector_get(start_obj, &start, 8, count, "start") == 0) {
        got = 1;
        if (vector_get(best_obj, &best, 4, count, "best") == 0) {
            got = 2;
            if (vector_get(second_obj, &second, 4, count, "second") == 0) {
                got = 3;
                if (vector_get(vel_obj, &vel, 4, count, "velocity") == 0)
                    got = 4;
            }
        }
    }
    PyObject *result = NULL;
    if (got == 4) {
        Py_ssize_t steps = off.cols, half = (steps - 1) / 2, n = dd.rows;
        int ok = steps >= 1 && off.ld == steps && q_begin - half >= 0 && q_end - 1 + half < dd.cols &&
                 rwin_half >= 0 && count > 0;
        const int32_t *offsets = (const int32_t *)off.data;
        for (Py_ssize_t i = 0; ok && i < off.rows * steps; i++)
            ok = offsets[i] >= 0;
        if (count == 0) {
            result = Py_NewRef(Py_None);
        } else if (!ok) {
            PyErr_SetString(PyExc_ValueError, "search: queries, offsets or window out of range");
        } else {
            const float **rows = malloc(sizeof(float *) * (size_t)(n + 1));
            float *inf_row = malloc(sizeof(float) * (size_t)dd.cols);
            float *score = malloc(sizeof(float) * (size_t)(n + 1) * MAX_LANES);
            if (!rows || !inf_row || !score) {
                PyErr_NoMemory();
            } else {
                for (Py_ssize_t r = 0; r < n; r++)
                    rows[r] = (const float *)dd.data + r * dd.ld;
                for (Py_ssize_t c = 0; c < dd.cols; c++)
                    inf_row[c] = INFINITY;
                rows[n] = inf_row;
                search_kernel kernel = PB_PICK(search, path);
                Py_BEGIN_ALLOW_THREADS
                kernel(rows, n, q_begin, q_end, offsets, (int)off.rows, (int)steps, rwin_half, (int64_t *)start.buf,
                       (float *)best.buf, (float *)second.buf, (int32_t *)vel.buf, score);
                Py_END_ALLOW_THREADS
                result = Py_NewRef(Py_None);
            }
            free(rows);
            free(inf_row);
            free(score);
        }
    }
    if (got >= 1)
        PyBuffer_Release(&start);
    if (got >= 2)
        PyBuffer_Release(&best);
    if (got >= 3)
        PyBuffer_Release(&second);
    if (got >= 4)
        PyBuffer_Release(&vel);
    PyBuffer_Release(&dd.view);
    PyBuffer_Release(&off.view);
    return result;
}

/* supported(path) -> bool */
static PyObject *py_supported(PyObject *self, PyObject *args)
{
    int path;
    if (!PyArg_ParseTuple(args, "i", &path))
        return NULL;
    return PyBool_FromLong(path_supported(path));
}

static PyMethodDef methods[] = {
    {"sad", py_sad, METH_VARARGS, "sad(path, a, b, out, divisor): out[i, j] = SAD(a[i], b[j]) / divisor."},
    {"patch_normalise", py_patch_normalise, METH_VARARGS,
     "patch_normalise(src, dst, height, width, patch, flat_to_127): OpenSeqSLAM patch normalisation."},
    {"enhance_block", py_enhance_block, METH_VARARGS,
     "enhance_block(path, src, src_row0, n_total, dst, row_a, row_b, half) -> minimum of the block."},
    {"enhance_inplace", py_enhance_inplace, METH_VARARGS,
     "enhance_inplace(path, d, half) -> minimum; enhances all rows of d in place."},
    {"subtract", py_subtract, METH_VARARGS, "subtract(path, d, value): d -= value in place."},
    {"search", py_search, METH_VARARGS,
     "search(path, dd, q_begin, q_end, offsets, rwin_half, start, best, second, velocity)."},
    {"supported", py_supported, METH_VARARGS, "supported(path) -> whether the path runs on this machine."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernels", "Compiled SeqSLAM kernels.", -1, methods};

PyMODINIT_FUNC PyInit__kernels(void)
{
    PyObject *m = PyModule_Create(&module);
    if (m == NULL)
        return NULL;
    if (PyModule_AddIntConstant(m, "PORTABLE", PATH_PORTABLE) < 0 || PyModule_AddIntConstant(m, "AVX2", PATH_AVX2) < 0 ||
        PyModule_AddIntConstant(m, "AVX512BW", PATH_AVX512BW) < 0 || PyModule_AddIntConstant(m, "NEON", PATH_NEON) < 0 ||
        PyModule_AddIntConstant(m, "LANES", MAX_LANES) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
