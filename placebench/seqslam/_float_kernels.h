/* Contrast enhancement and sequence search, written once in plain C and compiled once per
 * instruction set (this file is included with KATTR / KNAME set to a target attribute and a
 * name suffix). The compiler vectorises across independent columns or queries only, never
 * across a sum, and the build disables floating-point contraction, so every instantiation
 * performs the same IEEE operations in the same order and gives the same bits.
 *
 * Matrices are row-major float32: rows are database images, columns are queries.
 */

#ifndef SEGMENT
#define SEGMENT 512   /* columns processed together in the contrast enhancement */
#define LANES 16      /* queries searched together */
/* NaN-ignoring minimum (Octave's min): a NaN never replaces a number. */
#define PB_NANMIN(best, x) (((x) < (best) || (best) != (best)) ? (x) : (best))
#endif

/* One output row segment of the local contrast enhancement.
 *
 * window[0..count) point at the rows of the window (already offset to the segment's first
 * column), centre at the row being enhanced; dst may be the same memory as centre. mean and
 * squares are scratch of `width` floats. Returns the smallest output (NaN ignored; NaN if none).
 */
KATTR static float KNAME(enhance_segment)(const float *const *window, ptrdiff_t count, const float *centre,
                                          float *dst, ptrdiff_t width, float *restrict mean,
                                          float *restrict squares)
{
    const float n = (float)count, dof = (float)(count - 1);
    for (ptrdiff_t j = 0; j < width; j++)
        mean[j] = 0.0f;
    for (ptrdiff_t r = 0; r < count; r++) {
        const float *restrict row = window[r];
        for (ptrdiff_t j = 0; j < width; j++)
            mean[j] += row[j];
    }
    for (ptrdiff_t j = 0; j < width; j++) {
        mean[j] = mean[j] / n;
        squares[j] = 0.0f;
    }
    for (ptrdiff_t r = 0; r < count; r++) {
        const float *restrict row = window[r];
        for (ptrdiff_t j = 0; j < width; j++) {
            float deviation = row[j] - mean[j];
            float square = deviation * deviation;
            squares[j] += square;
        }
    }
    float lowest = NAN;
    for (ptrdiff_t j = 0; j < width; j++) {
        float value = (centre[j] - mean[j]) / sqrtf(squares[j] / dof);
        dst[j] = value;
        lowest = PB_NANMIN(lowest, value);
    }
    return lowest;
}

/* Enhanced rows [row_a, row_b) of the full matrix (n_total rows) into dst (row 0 = row_a).
 * src holds rows [src_row0, src_row0 + src_rows) of the matrix; it must cover every window.
 * Both have `width` columns. Returns the smallest output. */
KATTR static float KNAME(enhance_block)(const float *src, ptrdiff_t src_ld, ptrdiff_t src_row0, float *dst,
                                        ptrdiff_t dst_ld, ptrdiff_t width, ptrdiff_t n_total, ptrdiff_t row_a,
                                        ptrdiff_t row_b, ptrdiff_t half, const float **window, float *scratch)
{
    float lowest = NAN;
    for (ptrdiff_t c0 = 0; c0 < width; c0 += SEGMENT) {
        ptrdiff_t w = width - c0 < SEGMENT ? width - c0 : SEGMENT;
        for (ptrdiff_t i = row_a; i < row_b; i++) {
            ptrdiff_t lo = i - half > 0 ? i - half : 0;
            ptrdiff_t hi = i + half < n_total - 1 ? i + half : n_total - 1;
            for (ptrdiff_t r = lo; r <= hi; r++)
                window[r - lo] = src + (r - src_row0) * src_ld + c0;
            float m = KNAME(enhance_segment)(window, hi - lo + 1, src + (i - src_row0) * src_ld + c0,
                                             dst + (i - row_a) * dst_ld + c0, w, scratch, scratch + SEGMENT);
            lowest = PB_NANMIN(lowest, m);
        }
    }
    return lowest;
}

/* The whole enhancement in place: d has n rows and `width` columns. The original values of the
 * `half` rows above the current one are kept in a ring, so only O(half x SEGMENT) extra memory
 * is used. Returns the smallest output. */
KATTR static float KNAME(enhance_inplace)(float *d, ptrdiff_t ld, ptrdiff_t n, ptrdiff_t width, ptrdiff_t half,
                                          const float **window, float *scratch, float *ring, float *row_out)
{
    float lowest = NAN;
    for (ptrdiff_t c0 = 0; c0 < width; c0 += SEGMENT) {
        ptrdiff_t w = width - c0 < SEGMENT ? width - c0 : SEGMENT;
        for (ptrdiff_t i = 0; i < n; i++) {
            ptrdiff_t lo = i - half > 0 ? i - half : 0;
            ptrdiff_t hi = i + half < n - 1 ? i + half : n - 1;
            for (ptrdiff_t r = lo; r <= hi; r++)
                window[r - lo] = r < i ? ring + (r % half) * SEGMENT : d + r * ld + c0;
            float *centre = d + i * ld + c0;
            float m = KNAME(enhance_segment)(window, hi - lo + 1, centre, row_out, w, scratch, scratch + SEGMENT);
            lowest = PB_NANMIN(lowest, m);
            if (half > 0)
                memcpy(ring + (i % half) * SEGMENT, centre, (size_t)w * sizeof(float));
            memcpy(centre, row_out, (size_t)w * sizeof(float));
        }
    }
    return lowest;
}

KATTR static void KNAME(subtract)(float *d, ptrdiff_t ld, ptrdiff_t rows, ptrdiff_t width, float value)
{
    for (ptrdiff_t i = 0; i < rows; i++) {
        float *restrict row = d + i * ld;
        for (ptrdiff_t j = 0; j < width; j++)
            row[j] = row[j] - value;
    }
}

/* Scores of every start s = 0..n (row n is the +inf row) for `lanes` consecutive queries whose
 * first trajectory column is `first` (an index into the rows). score[s * LANES + l]. */
KATTR static inline void KNAME(score_lanes)(const float *const *rows, ptrdiff_t n, ptrdiff_t first,
                                            const int32_t *offsets, int velocities, int steps, ptrdiff_t lanes,
                                            float *restrict score, float *restrict best_value,
                                            int64_t *restrict best_start)
{
    for (ptrdiff_t l = 0; l < lanes; l++) {
        best_value[l] = NAN;
        best_start[l] = 0;
    }
    for (ptrdiff_t s = 0; s <= n; s++) {
        float lowest[LANES];
        for (ptrdiff_t l = 0; l < lanes; l++)
            lowest[l] = NAN;
        for (int v = 0; v < velocities; v++) {
            const int32_t *offset = offsets + (ptrdiff_t)v * steps;
            float acc[LANES];
            for (ptrdiff_t l = 0; l < lanes; l++)
                acc[l] = 0.0f;
            for (int k = 0; k < steps; k++) {
                ptrdiff_t r = s + offset[k];
                const float *restrict p = rows[r < n ? r : n] + first + k;
                for (ptrdiff_t l = 0; l < lanes; l++)
                    acc[l] += p[l];
            }
            for (ptrdiff_t l = 0; l < lanes; l++)
                lowest[l] = PB_NANMIN(lowest[l], acc[l]);
        }
        float *restrict out = score + s * LANES;
        for (ptrdiff_t l = 0; l < lanes; l++) {
            out[l] = lowest[l];
            int better = lowest[l] < best_value[l] || (best_value[l] != best_value[l] && lowest[l] == lowest[l]);
            best_value[l] = better ? lowest[l] : best_value[l];
            best_start[l] = better ? s : best_start[l];
        }
    }
}

/* The best score outside the window |s - best_start| <= rwin_half (NaN if there is none). */
KATTR static inline void KNAME(second_lanes)(const float *restrict score, ptrdiff_t n, ptrdiff_t lanes,
                                             const int64_t *restrict best_start, ptrdiff_t rwin_half,
                                             float *restrict second)
{
    for (ptrdiff_t l = 0; l < lanes; l++)
        second[l] = NAN;
    for (ptrdiff_t s = 0; s <= n; s++) {
        const float *restrict row = score + s * LANES;
        for (ptrdiff_t l = 0; l < lanes; l++) {
            ptrdiff_t distance = s - best_start[l];
            int outside = distance > rwin_half || distance < -rwin_half;
            float candidate = outside ? row[l] : NAN;
            second[l] = PB_NANMIN(second[l], candidate);
        }
    }
}

/* Sequence search for queries [q_begin, q_end). rows[0..n) point at the database rows, already
 * offset so that column index c of the matrix is rows[r][c]; rows[n] is a row of +inf.
 * half = ds / 2; the trajectory of query q uses columns q - half .. q + half. */
KATTR static void KNAME(search)(const float *const *rows, ptrdiff_t n, ptrdiff_t q_begin, ptrdiff_t q_end,
                                const int32_t *offsets, int velocities, int steps, ptrdiff_t rwin_half,
                                int64_t *out_start, float *out_best, float *out_second, int32_t *out_velocity,
                                float *score)
{
    const ptrdiff_t half = (steps - 1) / 2;
    for (ptrdiff_t q0 = q_begin; q0 < q_end; q0 += LANES) {
        ptrdiff_t lanes = q_end - q0 < LANES ? q_end - q0 : LANES;
        float *best = out_best + (q0 - q_begin), *second = out_second + (q0 - q_begin);
        int64_t *start = out_start + (q0 - q_begin);
        if (lanes == LANES)
            KNAME(score_lanes)(rows, n, q0 - half, offsets, velocities, steps, LANES, score, best, start);
        else
            KNAME(score_lanes)(rows, n, q0 - half, offsets, velocities, steps, lanes, score, best, start);
        KNAME(second_lanes)(score, n, lanes, start, rwin_half, second);
        /* The velocity that gave the best start's score: the first one attaining it. */
        for (ptrdiff_t l = 0; l < lanes; l++) {
            float lowest = NAN;
            int32_t chosen = 0;
            for (int v = 0; v < velocities; v++) {
                const int32_t *offset = offsets + (ptrdiff_t)v * steps;
                float acc = 0.0f;
                for (int k = 0; k < steps; k++) {
                    ptrdiff_t r = start[l] + offset[k];
                    acc += rows[r < n ? r : n][q0 - half + k + l];
                }
                if (acc < lowest || (lowest != lowest && acc == acc)) {
                    lowest = acc;
                    chosen = v;
                }
            }
            out_velocity[q0 - q_begin + l] = chosen;
        }
    }
}
