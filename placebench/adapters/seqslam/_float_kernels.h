/* Contrast enhancement and sequence search, written once with the compiler's generic vector
 * types and compiled once per instruction set: this file is included with KATTR set to a target
 * attribute, KNAME to a name suffix, KWIDTH to the native number of float lanes and KSQRT to a
 * vector square root (defined on KNAME(vf)). Vectors run
 * across independent columns or queries only, never across a sum, and the build disables
 * floating-point contraction, so every instantiation, and the scalar tails, perform the same
 * IEEE operations in the same order and give the same bits.
 *
 * Matrices are row-major float32: rows are database images, columns are queries.
 */

#ifndef PB_FLOAT_KERNELS_COMMON
#define PB_FLOAT_KERNELS_COMMON
#define MAX_LANES 16
#define PREFETCH_ROWS 16 /* how many start rows ahead the search prefetches */
/* NaN-ignoring minimum (Octave's min): a NaN never replaces a number. */
#define PB_NANMIN(best, x) (((x) < (best) || (best) != (best)) ? (x) : (best))
#endif

#define LANES KWIDTH
#define pb_vf KNAME(vf)
#define pb_vi KNAME(vi)

#define PB_INLINE KATTR static inline __attribute__((always_inline))

PB_INLINE pb_vf KNAME(load)(const float *p)
{
    pb_vf v;
    memcpy(&v, p, sizeof v);
    return v;
}

PB_INLINE void KNAME(store)(float *p, pb_vf v) { memcpy(p, &v, sizeof v); }

PB_INLINE pb_vf KNAME(splat)(float x) { return (pb_vf){0} + x; }

PB_INLINE pb_vf KNAME(select)(pb_vi mask, pb_vf yes, pb_vf no)
{
    return (pb_vf)((mask & (pb_vi)yes) | (~mask & (pb_vi)no));
}

PB_INLINE pb_vf KNAME(nanmin)(pb_vf best, pb_vf x) { return KNAME(select)((x < best) | (best != best), x, best); }

PB_INLINE float KNAME(reduce_nanmin)(pb_vf v)
{
    float lowest = NAN;
    for (int l = 0; l < LANES; l++)
        lowest = PB_NANMIN(lowest, v[l]);
    return lowest;
}

/* One enhanced value from its window (the scalar twin of the vector loop below). */
PB_INLINE float KNAME(enhance_one)(const float *const *window, ptrdiff_t count, float centre, ptrdiff_t j)
{
    const float n = (float)count, dof = (float)(count - 1);
    float sum = 0.0f;
    for (ptrdiff_t r = 0; r < count; r++)
        sum += window[r][j];
    float mean = sum / n, squares = 0.0f;
    for (ptrdiff_t r = 0; r < count; r++) {
        float deviation = window[r][j] - mean;
        float square = deviation * deviation;
        squares += square;
    }
    return (centre - mean) / sqrtf(squares / dof);
}

/* One output row of the local contrast enhancement over `width` columns.
 * window[0..count) point at the rows of the window, centre at the row being enhanced; dst may
 * be the same memory as centre. Returns the smallest output (NaN ignored; NaN if none). */
KATTR static float KNAME(enhance_row)(const float *const *window, ptrdiff_t count, const float *centre, float *dst,
                                      ptrdiff_t width)
{
    const pb_vf n = KNAME(splat)((float)count), dof = KNAME(splat)((float)(count - 1));
    pb_vf lowest = KNAME(splat)(NAN);
    ptrdiff_t j = 0;
    for (; j + LANES <= width; j += LANES) {
        pb_vf sum = KNAME(splat)(0.0f);
        for (ptrdiff_t r = 0; r < count; r++)
            sum += KNAME(load)(window[r] + j);
        pb_vf mean = sum / n, squares = KNAME(splat)(0.0f);
        for (ptrdiff_t r = 0; r < count; r++) {
            pb_vf deviation = KNAME(load)(window[r] + j) - mean;
            pb_vf square = deviation * deviation;
            squares += square;
        }
        pb_vf value = (KNAME(load)(centre + j) - mean) / KSQRT(squares / dof);
        KNAME(store)(dst + j, value);
        lowest = KNAME(nanmin)(lowest, value);
    }
    float result = KNAME(reduce_nanmin)(lowest);
    for (; j < width; j++) {
        float value = KNAME(enhance_one)(window, count, centre[j], j);
        dst[j] = value;
        result = PB_NANMIN(result, value);
    }
    return result;
}

/* Enhanced rows [row_a, row_b) of the full matrix (n_total rows) into dst (row 0 = row_a).
 * src holds rows [src_row0, src_row0 + src_rows) of the matrix; it must cover every window.
 * Both have `width` columns. Returns the smallest output. */
KATTR static float KNAME(enhance_block)(const float *src, ptrdiff_t src_ld, ptrdiff_t src_row0, float *dst,
                                        ptrdiff_t dst_ld, ptrdiff_t width, ptrdiff_t n_total, ptrdiff_t row_a,
                                        ptrdiff_t row_b, ptrdiff_t half, const float **window)
{
    float lowest = NAN;
    for (ptrdiff_t i = row_a; i < row_b; i++) {
        ptrdiff_t lo = i - half > 0 ? i - half : 0;
        ptrdiff_t hi = i + half < n_total - 1 ? i + half : n_total - 1;
        for (ptrdiff_t r = lo; r <= hi; r++)
            window[r - lo] = src + (r - src_row0) * src_ld;
        float m = KNAME(enhance_row)(window, hi - lo + 1, src + (i - src_row0) * src_ld, dst + (i - row_a) * dst_ld,
                                     width);
        lowest = PB_NANMIN(lowest, m);
    }
    return lowest;
}

/* The whole enhancement in place over columns processed `segment` at a time: d has n rows and
 * `width` columns. The original values of the current row and the `half` rows above it are kept
 * in a ring of half + 1 rows, so only O(half x segment) extra memory is used. */
KATTR static float KNAME(enhance_inplace)(float *d, ptrdiff_t ld, ptrdiff_t n, ptrdiff_t width, ptrdiff_t half,
                                          ptrdiff_t segment, const float **window, float *ring)
{
    float lowest = NAN;
    for (ptrdiff_t c0 = 0; c0 < width; c0 += segment) {
        ptrdiff_t w = width - c0 < segment ? width - c0 : segment;
        for (ptrdiff_t i = 0; i < n; i++) {
            ptrdiff_t lo = i - half > 0 ? i - half : 0;
            ptrdiff_t hi = i + half < n - 1 ? i + half : n - 1;
            float *centre = d + i * ld + c0;
            float *saved = ring + (i % (half + 1)) * segment;
            memcpy(saved, centre, (size_t)w * sizeof(float));
            for (ptrdiff_t r = lo; r <= hi; r++)
                window[r - lo] = r <= i ? ring + (r % (half + 1)) * segment : d + r * ld + c0;
            float m = KNAME(enhance_row)(window, hi - lo + 1, saved, centre, w);
            lowest = PB_NANMIN(lowest, m);
        }
    }
    return lowest;
}

KATTR static void KNAME(subtract)(float *d, ptrdiff_t ld, ptrdiff_t rows, ptrdiff_t width, float value)
{
    const pb_vf v = KNAME(splat)(value);
    for (ptrdiff_t i = 0; i < rows; i++) {
        float *row = d + i * ld;
        ptrdiff_t j = 0;
        for (; j + LANES <= width; j += LANES)
            KNAME(store)(row + j, KNAME(load)(row + j) - v);
        for (; j < width; j++)
            row[j] = row[j] - value;
    }
}

/* The score of start s for query column `first + ds/2`, and the first velocity attaining it. */
PB_INLINE float KNAME(score_one)(const float *const *rows, ptrdiff_t n, ptrdiff_t s, ptrdiff_t first,
                                 const int32_t *offsets, int velocities, int steps, int32_t *velocity)
{
    float lowest = NAN;
    int32_t chosen = 0;
    for (int v = 0; v < velocities; v++) {
        const int32_t *offset = offsets + (ptrdiff_t)v * steps;
        float acc = 0.0f;
        for (int k = 0; k < steps; k++) {
            ptrdiff_t r = s + offset[k];
            acc += rows[r < n ? r : n][first + k];
        }
        if (acc < lowest || (lowest != lowest && acc == acc)) {
            lowest = acc;
            chosen = v;
        }
    }
    *velocity = chosen;
    return lowest;
}

/* One query at a time (for ranges shorter than a vector): score[s] is scratch of n + 1 floats. */
KATTR static void KNAME(search_one)(const float *const *rows, ptrdiff_t n, ptrdiff_t q, const int32_t *offsets,
                                    int velocities, int steps, ptrdiff_t rwin_half, int64_t *out_start,
                                    float *out_best, float *out_second, int32_t *out_velocity, float *score)
{
    const ptrdiff_t first = q - (steps - 1) / 2;
    float best = NAN;
    ptrdiff_t start = 0;
    int32_t unused;
    for (ptrdiff_t s = 0; s <= n; s++) {
        float value = KNAME(score_one)(rows, n, s, first, offsets, velocities, steps, &unused);
        score[s] = value;
        if (value < best || (best != best && value == value)) {
            best = value;
            start = s;
        }
    }
    float second = NAN;
    for (ptrdiff_t s = 0; s <= n; s++)
        if (s - start > rwin_half || start - s > rwin_half)
            second = PB_NANMIN(second, score[s]);
    KNAME(score_one)(rows, n, start, first, offsets, velocities, steps, out_velocity);
    *out_start = start;
    *out_best = best;
    *out_second = second;
}

/* LANES consecutive queries q0 .. q0 + LANES - 1 at once; score is scratch of (n + 1) x LANES. */
KATTR static void KNAME(search_lanes)(const float *const *rows, ptrdiff_t n, ptrdiff_t q0, const int32_t *offsets,
                                      int velocities, int steps, ptrdiff_t rwin_half, int64_t *out_start,
                                      float *out_best, float *out_second, int32_t *out_velocity, float *score)
{
    const ptrdiff_t first = q0 - (steps - 1) / 2;
    pb_vf best = KNAME(splat)(NAN);
    pb_vi start = (pb_vi){0};
    const int32_t reach = offsets[(ptrdiff_t)velocities * steps - 1]; /* furthest row offset */
    const ptrdiff_t span = LANES + steps - 1;                         /* columns read per row */
    for (ptrdiff_t s = 0; s <= n; s++) {
        /* Rows are a matrix row apart, too far for the hardware prefetcher: fetch the row this
         * block will first need PREFETCH_ROWS iterations from now. */
        ptrdiff_t ahead = s + reach + PREFETCH_ROWS;
        if (ahead < n) {
            const float *row = rows[ahead] + first;
            for (ptrdiff_t c = 0; c < span; c += 16)
                __builtin_prefetch(row + c, 0, 3);
            __builtin_prefetch(row + span - 1, 0, 3);
        }
        pb_vf lowest = KNAME(splat)(NAN);
        for (int v = 0; v < velocities; v++) {
            const int32_t *offset = offsets + (ptrdiff_t)v * steps;
            pb_vf acc = KNAME(splat)(0.0f);
            for (int k = 0; k < steps; k++) {
                ptrdiff_t r = s + offset[k];
                acc += KNAME(load)(rows[r < n ? r : n] + first + k);
            }
            lowest = KNAME(nanmin)(lowest, acc);
        }
        KNAME(store)(score + s * LANES, lowest);
        pb_vi better = (lowest < best) | ((best != best) & (lowest == lowest));
        best = KNAME(select)(better, lowest, best);
        start = (better & ((pb_vi){0} + (int32_t)s)) | (~better & start);
    }
    pb_vf second = KNAME(splat)(NAN);
    const pb_vf none = KNAME(splat)(NAN);
    for (ptrdiff_t s = 0; s <= n; s++) {
        pb_vi distance = ((pb_vi){0} + (int32_t)s) - start;
        pb_vi outside = (distance > (int32_t)rwin_half) | (distance < -(int32_t)rwin_half);
        second = KNAME(nanmin)(second, KNAME(select)(outside, KNAME(load)(score + s * LANES), none));
    }
    for (int l = 0; l < LANES; l++) {
        out_start[l] = start[l];
        out_best[l] = best[l];
        out_second[l] = second[l];
        KNAME(score_one)(rows, n, start[l], first + l, offsets, velocities, steps, out_velocity + l);
    }
}

/* Sequence search for queries [q_begin, q_end). rows[0..n) point at the database rows, so that
 * column c of the matrix is rows[r][c]; rows[n] is a row of +inf. The trajectory of query q
 * uses columns q - (steps-1)/2 .. q + (steps-1)/2. A last partial vector is shifted back to
 * end at q_end (its overlap is recomputed with the same result). */
KATTR static void KNAME(search)(const float *const *rows, ptrdiff_t n, ptrdiff_t q_begin, ptrdiff_t q_end,
                                const int32_t *offsets, int velocities, int steps, ptrdiff_t rwin_half,
                                int64_t *out_start, float *out_best, float *out_second, int32_t *out_velocity,
                                float *score)
{
    if (q_end - q_begin < LANES) {
        for (ptrdiff_t q = q_begin; q < q_end; q++) {
            ptrdiff_t o = q - q_begin;
            KNAME(search_one)(rows, n, q, offsets, velocities, steps, rwin_half, out_start + o, out_best + o,
                              out_second + o, out_velocity + o, score);
        }
        return;
    }
    for (ptrdiff_t q0 = q_begin; q0 < q_end; q0 += LANES) {
        ptrdiff_t q = q0 + LANES <= q_end ? q0 : q_end - LANES;
        ptrdiff_t o = q - q_begin;
        KNAME(search_lanes)(rows, n, q, offsets, velocities, steps, rwin_half, out_start + o, out_best + o,
                            out_second + o, out_velocity + o, score);
    }
}

/* OpenSeqSLAM's patch normalisation of one image (uint8, row-major, height x width), in float64:
 * each pixel of a whole tile becomes 127 + round((p - mean) / std), round half away from zero,
 * saturated; NaN (a flat tile) becomes `flat` (0 in the original). Tile sums run in Matlab's
 * column-major order; the per-pixel loop runs along image rows so that it vectorises.
 * mean_row, std_row, pixel_row and value_row are scratch of `width` items. */
KATTR static void KNAME(patch_normalise_image)(const uint8_t *src, uint8_t *dst, ptrdiff_t height, ptrdiff_t width,
                                               ptrdiff_t patch, double flat, double *restrict mean_row,
                                               double *restrict std_row, double *restrict pixel_row,
                                               int32_t *restrict value_row)
{
    memcpy(dst, src, (size_t)(height * width));
    const double count = (double)(patch * patch);
    const ptrdiff_t covered = width / patch * patch;
    for (ptrdiff_t y0 = 0; y0 + patch <= height; y0 += patch) {
        for (ptrdiff_t x0 = 0; x0 < covered; x0 += patch) {
            double total = 0.0;
            for (ptrdiff_t x = x0; x < x0 + patch; x++)
                for (ptrdiff_t y = y0; y < y0 + patch; y++)
                    total += (double)src[y * width + x];
            double mean = total / count, squares = 0.0;
            for (ptrdiff_t x = x0; x < x0 + patch; x++)
                for (ptrdiff_t y = y0; y < y0 + patch; y++) {
                    double deviation = (double)src[y * width + x] - mean;
                    double square = deviation * deviation;
                    squares += square;
                }
            double std = sqrt(squares / (count - 1.0));
            for (ptrdiff_t x = x0; x < x0 + patch; x++) {
                mean_row[x] = mean;
                std_row[x] = std;
            }
        }
        for (ptrdiff_t y = y0; y < y0 + patch; y++) {
            const uint8_t *restrict in = src + y * width;
            uint8_t *restrict out = dst + y * width;
            for (ptrdiff_t x = 0; x < covered; x++)
                pixel_row[x] = (double)in[x];
            for (ptrdiff_t x = 0; x < covered; x++) {
                double z = (pixel_row[x] - mean_row[x]) / std_row[x];
                int is_number = z == z;
                /* |z| <= sqrt(patch^2 - 1), so truncation is floor and fits an int32. */
                double magnitude = is_number ? fabs(z) : 0.0;
                double whole = (double)(int32_t)magnitude;
                double rounded = whole + (magnitude - whole >= 0.5 ? 1.0 : 0.0);
                double value = 127.0 + (z < 0.0 ? -rounded : rounded);
                value = value < 0.0 ? 0.0 : value;
                value = value > 255.0 ? 255.0 : value;
                value_row[x] = is_number ? (int32_t)value : (int32_t)flat;
            }
            for (ptrdiff_t x = 0; x < covered; x++)
                out[x] = (uint8_t)value_row[x];
        }
    }
}

#undef PB_INLINE
#undef LANES
#undef pb_vf
#undef pb_vi
