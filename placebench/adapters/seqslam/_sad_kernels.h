/* Sum of absolute differences between every row of A and every row of B.
 *
 * out[i * ldo + j] = (float) sum_k |A[i][k] - B[j][k]| / divisor
 *
 * Every path accumulates exact integers (64-bit) and converts once, so all paths give the same
 * bits. Rows are bytes; a row is `len` bytes long. Query rows are processed in cache blocks of
 * QUERY_BLOCK rows that stay in L2 while the database rows stream past.
 */
#ifndef PLACEBENCH_SAD_KERNELS_H
#define PLACEBENCH_SAD_KERNELS_H

#include <stddef.h>
#include <stdint.h>

#define QUERY_BLOCK 384

typedef void (*sad_kernel)(const uint8_t *a, ptrdiff_t lda, ptrdiff_t na, const uint8_t *b, ptrdiff_t ldb,
                           ptrdiff_t nb, ptrdiff_t len, float *out, ptrdiff_t ldo, float divisor);

/* 32-bit partial sums over chunks of 2^16 bytes cannot overflow, and let compilers vectorise. */
static uint64_t sad_pair_scalar(const uint8_t *x, const uint8_t *y, ptrdiff_t len)
{
    uint64_t total = 0;
    for (ptrdiff_t k0 = 0; k0 < len; k0 += 65536) {
        ptrdiff_t k1 = len - k0 < 65536 ? len : k0 + 65536;
        uint32_t part = 0;
        for (ptrdiff_t k = k0; k < k1; k++) {
            int difference = (int)x[k] - (int)y[k];
            part += (uint32_t)(difference < 0 ? -difference : difference);
        }
        total += part;
    }
    return total;
}

static void sad_scalar(const uint8_t *a, ptrdiff_t lda, ptrdiff_t na, const uint8_t *b, ptrdiff_t ldb,
                       ptrdiff_t nb, ptrdiff_t len, float *out, ptrdiff_t ldo, float divisor)
{
    for (ptrdiff_t jb = 0; jb < nb; jb += QUERY_BLOCK) {
        ptrdiff_t je = jb + QUERY_BLOCK < nb ? jb + QUERY_BLOCK : nb;
        for (ptrdiff_t i = 0; i < na; i++)
            for (ptrdiff_t j = jb; j < je; j++)
                out[i * ldo + j] = (float)sad_pair_scalar(a + i * lda, b + j * ldb, len) / divisor;
    }
}

#if defined(__x86_64__) || defined(_M_X64)
#include <immintrin.h>

#define PB_AVX512 __attribute__((target("avx512f,avx512bw")))
#define PB_AVX2 __attribute__((target("avx2")))

PB_AVX512 static uint64_t sad_pair_avx512(const uint8_t *x, const uint8_t *y, ptrdiff_t len)
{
    __m512i acc = _mm512_setzero_si512();
    ptrdiff_t k = 0;
    for (; k + 64 <= len; k += 64)
        acc = _mm512_add_epi64(acc, _mm512_sad_epu8(_mm512_loadu_si512(x + k), _mm512_loadu_si512(y + k)));
    if (k < len) {
        __mmask64 mask = ((__mmask64)1 << (len - k)) - 1;
        acc = _mm512_add_epi64(acc, _mm512_sad_epu8(_mm512_maskz_loadu_epi8(mask, x + k),
                                                    _mm512_maskz_loadu_epi8(mask, y + k)));
    }
    return (uint64_t)_mm512_reduce_add_epi64(acc);
}

/* A 4 x 4 tile: 16 accumulators, 4 database rows held while 4 query rows are loaded. */
#define SAD512_ROW(c0, c1, c2, c3, av)                  \
    c0 = _mm512_add_epi64(c0, _mm512_sad_epu8(av, b0)); \
    c1 = _mm512_add_epi64(c1, _mm512_sad_epu8(av, b1)); \
    c2 = _mm512_add_epi64(c2, _mm512_sad_epu8(av, b2)); \
    c3 = _mm512_add_epi64(c3, _mm512_sad_epu8(av, b3));

#define SAD512_STEP(LOAD)                                                                      \
    {                                                                                          \
        __m512i b0 = LOAD(q0 + k), b1 = LOAD(q1 + k), b2 = LOAD(q2 + k), b3 = LOAD(q3 + k); \
        __m512i a0 = LOAD(r0 + k), a1 = LOAD(r1 + k), a2 = LOAD(r2 + k), a3 = LOAD(r3 + k); \
        SAD512_ROW(c00, c01, c02, c03, a0)                                                     \
        SAD512_ROW(c10, c11, c12, c13, a1)                                                     \
        SAD512_ROW(c20, c21, c22, c23, a2)                                                     \
        SAD512_ROW(c30, c31, c32, c33, a3)                                                     \
    }

#define PB_LOADU512(p) _mm512_loadu_si512(p)
#define PB_LOADMASK512(p) _mm512_maskz_loadu_epi8(mask, p)

PB_AVX512 static void sad_tile4x4_avx512(const uint8_t *r0, ptrdiff_t lda, const uint8_t *q0, ptrdiff_t ldb,
                                         ptrdiff_t len, float *out, ptrdiff_t ldo, float divisor)
{
    const uint8_t *r1 = r0 + lda, *r2 = r1 + lda, *r3 = r2 + lda;
    const uint8_t *q1 = q0 + ldb, *q2 = q1 + ldb, *q3 = q2 + ldb;
    __m512i c00 = _mm512_setzero_si512(), c01 = c00, c02 = c00, c03 = c00;
    __m512i c10 = c00, c11 = c00, c12 = c00, c13 = c00;
    __m512i c20 = c00, c21 = c00, c22 = c00, c23 = c00;
    __m512i c30 = c00, c31 = c00, c32 = c00, c33 = c00;
    ptrdiff_t k = 0;
    for (; k + 64 <= len; k += 64)
        SAD512_STEP(PB_LOADU512)
    if (k < len) {
        __mmask64 mask = ((__mmask64)1 << (len - k)) - 1;
        SAD512_STEP(PB_LOADMASK512)
    }
#define PB_STORE512(row, col, acc) out[(row) * ldo + (col)] = (float)(uint64_t)_mm512_reduce_add_epi64(acc) / divisor;
    PB_STORE512(0, 0, c00) PB_STORE512(0, 1, c01) PB_STORE512(0, 2, c02) PB_STORE512(0, 3, c03)
    PB_STORE512(1, 0, c10) PB_STORE512(1, 1, c11) PB_STORE512(1, 2, c12) PB_STORE512(1, 3, c13)
    PB_STORE512(2, 0, c20) PB_STORE512(2, 1, c21) PB_STORE512(2, 2, c22) PB_STORE512(2, 3, c23)
    PB_STORE512(3, 0, c30) PB_STORE512(3, 1, c31) PB_STORE512(3, 2, c32) PB_STORE512(3, 3, c33)
#undef PB_STORE512
}

PB_AVX512 static void sad_avx512(const uint8_t *a, ptrdiff_t lda, ptrdiff_t na, const uint8_t *b, ptrdiff_t ldb,
                                 ptrdiff_t nb, ptrdiff_t len, float *out, ptrdiff_t ldo, float divisor)
{
    for (ptrdiff_t jb = 0; jb < nb; jb += QUERY_BLOCK) {
        ptrdiff_t je = jb + QUERY_BLOCK < nb ? jb + QUERY_BLOCK : nb;
        ptrdiff_t i = 0;
        for (; i + 4 <= na; i += 4) {
            ptrdiff_t j = jb;
            for (; j + 4 <= je; j += 4)
                sad_tile4x4_avx512(a + i * lda, lda, b + j * ldb, ldb, len, out + i * ldo + j, ldo, divisor);
            for (; j < je; j++)
                for (ptrdiff_t r = i; r < i + 4; r++)
                    out[r * ldo + j] = (float)sad_pair_avx512(a + r * lda, b + j * ldb, len) / divisor;
        }
        for (; i < na; i++)
            for (ptrdiff_t j = jb; j < je; j++)
                out[i * ldo + j] = (float)sad_pair_avx512(a + i * lda, b + j * ldb, len) / divisor;
    }
}

PB_AVX2 static uint64_t hsum_avx2(__m256i v)
{
    __m128i s = _mm_add_epi64(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
    return (uint64_t)_mm_cvtsi128_si64(s) + (uint64_t)_mm_extract_epi64(s, 1);
}

PB_AVX2 static uint64_t sad_pair_avx2(const uint8_t *x, const uint8_t *y, ptrdiff_t len)
{
    __m256i acc = _mm256_setzero_si256();
    ptrdiff_t k = 0;
    for (; k + 32 <= len; k += 32)
        acc = _mm256_add_epi64(acc, _mm256_sad_epu8(_mm256_loadu_si256((const __m256i *)(x + k)),
                                                    _mm256_loadu_si256((const __m256i *)(y + k))));
    return hsum_avx2(acc) + sad_pair_scalar(x + k, y + k, len - k);
}

/* A 4 x 2 tile: 8 accumulators fit the 16 ymm registers with the 6 loaded rows. */
PB_AVX2 static void sad_tile4x2_avx2(const uint8_t *r0, ptrdiff_t lda, const uint8_t *q0, ptrdiff_t ldb,
                                     ptrdiff_t len, float *out, ptrdiff_t ldo, float divisor)
{
    const uint8_t *r1 = r0 + lda, *r2 = r1 + lda, *r3 = r2 + lda, *q1 = q0 + ldb;
    __m256i c00 = _mm256_setzero_si256(), c01 = c00, c10 = c00, c11 = c00;
    __m256i c20 = c00, c21 = c00, c30 = c00, c31 = c00;
    ptrdiff_t k = 0;
    for (; k + 32 <= len; k += 32) {
        __m256i b0 = _mm256_loadu_si256((const __m256i *)(q0 + k));
        __m256i b1 = _mm256_loadu_si256((const __m256i *)(q1 + k));
        __m256i a0 = _mm256_loadu_si256((const __m256i *)(r0 + k));
        __m256i a1 = _mm256_loadu_si256((const __m256i *)(r1 + k));
        __m256i a2 = _mm256_loadu_si256((const __m256i *)(r2 + k));
        __m256i a3 = _mm256_loadu_si256((const __m256i *)(r3 + k));
        c00 = _mm256_add_epi64(c00, _mm256_sad_epu8(a0, b0));
        c01 = _mm256_add_epi64(c01, _mm256_sad_epu8(a0, b1));
        c10 = _mm256_add_epi64(c10, _mm256_sad_epu8(a1, b0));
        c11 = _mm256_add_epi64(c11, _mm256_sad_epu8(a1, b1));
        c20 = _mm256_add_epi64(c20, _mm256_sad_epu8(a2, b0));
        c21 = _mm256_add_epi64(c21, _mm256_sad_epu8(a2, b1));
        c30 = _mm256_add_epi64(c30, _mm256_sad_epu8(a3, b0));
        c31 = _mm256_add_epi64(c31, _mm256_sad_epu8(a3, b1));
    }
    ptrdiff_t rest = len - k;
#define PB_STORE256(row, col, acc, ra, qb)                                                                   \
    out[(row) * ldo + (col)] = (float)(hsum_avx2(acc) + sad_pair_scalar((ra) + k, (qb) + k, rest)) / divisor;
    PB_STORE256(0, 0, c00, r0, q0) PB_STORE256(0, 1, c01, r0, q1)
    PB_STORE256(1, 0, c10, r1, q0) PB_STORE256(1, 1, c11, r1, q1)
    PB_STORE256(2, 0, c20, r2, q0) PB_STORE256(2, 1, c21, r2, q1)
    PB_STORE256(3, 0, c30, r3, q0) PB_STORE256(3, 1, c31, r3, q1)
#undef PB_STORE256
}

PB_AVX2 static void sad_avx2(const uint8_t *a, ptrdiff_t lda, ptrdiff_t na, const uint8_t *b, ptrdiff_t ldb,
                             ptrdiff_t nb, ptrdiff_t len, float *out, ptrdiff_t ldo, float divisor)
{
    for (ptrdiff_t jb = 0; jb < nb; jb += QUERY_BLOCK) {
        ptrdiff_t je = jb + QUERY_BLOCK < nb ? jb + QUERY_BLOCK : nb;
        ptrdiff_t i = 0;
        for (; i + 4 <= na; i += 4) {
            ptrdiff_t j = jb;
            for (; j + 2 <= je; j += 2)
                sad_tile4x2_avx2(a + i * lda, lda, b + j * ldb, ldb, len, out + i * ldo + j, ldo, divisor);
            for (; j < je; j++)
                for (ptrdiff_t r = i; r < i + 4; r++)
                    out[r * ldo + j] = (float)sad_pair_avx2(a + r * lda, b + j * ldb, len) / divisor;
        }
        for (; i < na; i++)
            for (ptrdiff_t j = jb; j < je; j++)
                out[i * ldo + j] = (float)sad_pair_avx2(a + i * lda, b + j * ldb, len) / divisor;
    }
}
#endif /* x86-64 */

#if defined(__aarch64__)
#include <arm_neon.h>

/* vpadalq_u8 adds pairs of byte differences (at most 510) into 16-bit lanes; 128 steps stay
 * below 65,535, after which the lanes are widened into 32-bit accumulators. */
#define NEON_FLUSH_STEPS 128

static uint64_t sad_pair_neon(const uint8_t *x, const uint8_t *y, ptrdiff_t len)
{
    uint32x4_t wide = vdupq_n_u32(0);
    ptrdiff_t k = 0;
    while (k + 16 <= len) {
        uint16x8_t narrow = vdupq_n_u16(0);
        for (int step = 0; step < NEON_FLUSH_STEPS && k + 16 <= len; step++, k += 16)
            narrow = vpadalq_u8(narrow, vabdq_u8(vld1q_u8(x + k), vld1q_u8(y + k)));
        wide = vpadalq_u16(wide, narrow);
    }
    return vaddlvq_u32(wide) + sad_pair_scalar(x + k, y + k, len - k);
}

/* A 2 x 2 tile with the same flush rule. */
static void sad_tile2x2_neon(const uint8_t *r0, ptrdiff_t lda, const uint8_t *q0, ptrdiff_t ldb, ptrdiff_t len,
                             float *out, ptrdiff_t ldo, float divisor)
{
    const uint8_t *r1 = r0 + lda, *q1 = q0 + ldb;
    uint32x4_t w00 = vdupq_n_u32(0), w01 = w00, w10 = w00, w11 = w00;
    ptrdiff_t k = 0;
    while (k + 16 <= len) {
        uint16x8_t n00 = vdupq_n_u16(0), n01 = n00, n10 = n00, n11 = n00;
        for (int step = 0; step < NEON_FLUSH_STEPS && k + 16 <= len; step++, k += 16) {
            uint8x16_t a0 = vld1q_u8(r0 + k), a1 = vld1q_u8(r1 + k);
            uint8x16_t b0 = vld1q_u8(q0 + k), b1 = vld1q_u8(q1 + k);
            n00 = vpadalq_u8(n00, vabdq_u8(a0, b0));
            n01 = vpadalq_u8(n01, vabdq_u8(a0, b1));
            n10 = vpadalq_u8(n10, vabdq_u8(a1, b0));
            n11 = vpadalq_u8(n11, vabdq_u8(a1, b1));
        }
        w00 = vpadalq_u16(w00, n00);
        w01 = vpadalq_u16(w01, n01);
        w10 = vpadalq_u16(w10, n10);
        w11 = vpadalq_u16(w11, n11);
    }
    ptrdiff_t rest = len - k;
    out[0] = (float)(vaddlvq_u32(w00) + sad_pair_scalar(r0 + k, q0 + k, rest)) / divisor;
    out[1] = (float)(vaddlvq_u32(w01) + sad_pair_scalar(r0 + k, q1 + k, rest)) / divisor;
    out[ldo] = (float)(vaddlvq_u32(w10) + sad_pair_scalar(r1 + k, q0 + k, rest)) / divisor;
    out[ldo + 1] = (float)(vaddlvq_u32(w11) + sad_pair_scalar(r1 + k, q1 + k, rest)) / divisor;
}

static void sad_neon(const uint8_t *a, ptrdiff_t lda, ptrdiff_t na, const uint8_t *b, ptrdiff_t ldb,
                     ptrdiff_t nb, ptrdiff_t len, float *out, ptrdiff_t ldo, float divisor)
{
    for (ptrdiff_t jb = 0; jb < nb; jb += QUERY_BLOCK) {
        ptrdiff_t je = jb + QUERY_BLOCK < nb ? jb + QUERY_BLOCK : nb;
        ptrdiff_t i = 0;
        for (; i + 2 <= na; i += 2) {
            ptrdiff_t j = jb;
            for (; j + 2 <= je; j += 2)
                sad_tile2x2_neon(a + i * lda, lda, b + j * ldb, ldb, len, out + i * ldo + j, ldo, divisor);
            for (; j < je; j++)
                for (ptrdiff_t r = i; r < i + 2; r++)
                    out[r * ldo + j] = (float)sad_pair_neon(a + r * lda, b + j * ldb, len) / divisor;
        }
        for (; i < na; i++)
            for (ptrdiff_t j = jb; j < je; j++)
                out[i * ldo + j] = (float)sad_pair_neon(a + i * lda, b + j * ldb, len) / divisor;
    }
}
#endif /* aarch64 */

#endif /* PLACEBENCH_SAD_KERNELS_H */
