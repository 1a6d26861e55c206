/* The aarch64 build of the SeqSLAM kernels, run under qemu by tests/test_seqslam_arm.py:
 * reads a.bin and b.bin (uint8 images), runs patch normalisation, the NEON and portable SAD, the
 * in-place contrast enhancement and the sequence search, and writes each result to a file.
 * Usage: harness N_DB N_QUERY HEIGHT WIDTH (in the folder holding the inputs). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "_sad_kernels.h"
#define KATTR
#define KNAME(x) x##_portable
#define KWIDTH 4
typedef float vf_portable __attribute__((vector_size(16)));
typedef int32_t vi_portable __attribute__((vector_size(16)));
static inline __attribute__((always_inline)) vf_portable sqrt_portable(vf_portable v)
{ return (vf_portable)vsqrtq_f32((float32x4_t)v); }
#define KSQRT(v) sqrt_portable(v)
#include "_float_kernels.h"

static void *readall(const char *p, size_t n) { FILE *f = fopen(p, "rb"); void *b = malloc(n); if (fread(b, 1, n, f) != n) exit(2); fclose(f); return b; }
static void writeall(const char *p, const void *b, size_t n) { FILE *f = fopen(p, "wb"); fwrite(b, 1, n, f); fclose(f); }

int main(int argc, char **argv)
{
    long na = atol(argv[1]), nb = atol(argv[2]), h = atol(argv[3]), w = atol(argv[4]);
    long len = h * w;
    uint8_t *a = readall("a.bin", na * len), *b = readall("b.bin", nb * len);
    uint8_t *pa = calloc(na * len, 1), *pb = calloc(nb * len, 1);
    double *scratch = malloc(sizeof(double) * 4 * w);
    for (long i = 0; i < na; i++) patch_normalise_image_portable(a + i * len, pa + i * len, h, w, 8, 0.0, scratch, scratch + w, scratch + 2 * w, (int32_t *)(scratch + 3 * w));
    for (long i = 0; i < nb; i++) patch_normalise_image_portable(b + i * len, pb + i * len, h, w, 8, 0.0, scratch, scratch + w, scratch + 2 * w, (int32_t *)(scratch + 3 * w));
    writeall("pa.out", pa, na * len);
    float *d1 = malloc(sizeof(float) * na * nb), *d2 = malloc(sizeof(float) * na * nb);
    sad_neon(pa, len, na, pb, len, nb, len, d1, nb, (float)na);
    sad_scalar(pa, len, na, pb, len, nb, len, d2, nb, (float)na);
    writeall("d_neon.out", d1, sizeof(float) * na * nb);
    writeall("d_scalar.out", d2, sizeof(float) * na * nb);
    /* raw SAD of unnormalised images too (values up to 255) */
    float *r = malloc(sizeof(float) * na * nb);
    sad_neon(a, len, na, b, len, nb, len, r, nb, 1.0f);
    writeall("sad_raw_neon.out", r, sizeof(float) * na * nb);
    const float **window = malloc(sizeof(float *) * 11);
    float *ring = malloc(sizeof(float) * 6 * 512);
    float lowest = enhance_inplace_portable(d1, nb, na, nb, 5, 512, window, ring);
    for (long i = 0; i < na * nb; i++) d1[i] -= lowest;
    writeall("dd.out", d1, sizeof(float) * na * nb);
    int32_t offsets[5 * 11];
    for (int v = 0; v < 5; v++) for (int k = 0; k <= 10; k++) offsets[v * 11 + k] = (int32_t)floor(k * ((8.0 + v) / 10.0));
    const float **rows = malloc(sizeof(float *) * (na + 1));
    float *inf_row = malloc(sizeof(float) * nb);
    for (long c = 0; c < nb; c++) inf_row[c] = INFINITY;
    for (long i = 0; i < na; i++) rows[i] = d1 + i * nb;
    rows[na] = inf_row;
    long count = nb - 10;
    int64_t *start = malloc(8 * count); float *best = malloc(4 * count), *second = malloc(4 * count); int32_t *vel = malloc(4 * count);
    float *score = malloc(sizeof(float) * (na + 1) * 16);
    search_portable(rows, na, 5, nb - 5, offsets, 5, 11, 5, start, best, second, vel, score);
    writeall("start.out", start, 8 * count); writeall("best.out", best, 4 * count); writeall("second.out", second, 4 * count); writeall("vel.out", vel, 4 * count);
    return 0;
}
