/* raster's small-face test (renderers/raster/small_faces.py), one pass over a level's tetrahedra: which of each
 * tetrahedron's four faces may make a fragment. The same float32 operations, in the same order, as the numpy
 * reference there (small_faces.faces_covering; compiled without fused multiply-adds), so the two agree bit for
 * bit; see that module for why a face left out makes no fragment. */
#include <math.h>
#include <stdint.h>
#include <string.h>

/* FACE_CORNERS (scenes.sierpinski): face k's corners, outward-wound. */
static int face_corner(const int32_t *faces, int k, int i) { return faces[3 * k + i]; }

static inline float min2(float a, float b) { return a < b ? a : b; }
static inline float max2(float a, float b) { return a > b ? a : b; }

static int covers(const float *x, const float *y, const int32_t *faces, int k, float first_x, float first_y,
                  float span_x, float span_y, float e) {
    int a = face_corner(faces, k, 0), b = face_corner(faces, k, 1), c = face_corner(faces, k, 2);
    float area = (x[b] - x[a]) * (y[c] - y[a]) - (y[b] - y[a]) * (x[c] - x[a]);
    if (area == 0.0f) return 1; /* degenerate: kept */
    float side = area > 0.0f ? 1.0f : -1.0f;
    int corner[4] = {a, b, c, a};
    float ex[3], ey[3], slack[3];
    for (int i = 0; i < 3; i++) {
        ex[i] = x[corner[i + 1]] - x[corner[i]];
        ey[i] = y[corner[i + 1]] - y[corner[i]];
        slack[i] = e * sqrtf(ex[i] * ex[i] + ey[i] * ey[i]);
    }
    float lo_x = min2(min2(x[a], x[b]), x[c]) - e, hi_x = max2(max2(x[a], x[b]), x[c]) + e;
    float lo_y = min2(min2(y[a], y[b]), y[c]) - e, hi_y = max2(max2(y[a], y[b]), y[c]) + e;
    for (int dx = 0; (float)dx < span_x; dx++) {
        for (int dy = 0; (float)dy < span_y; dy++) {
            float px = first_x + ((float)dx + 0.5f), py = first_y + ((float)dy + 0.5f);
            int inside = px >= lo_x && px <= hi_x && py >= lo_y && py <= hi_y; /* the face's own box first */
            for (int i = 0; i < 3 && inside; i++) {
                float cross = ex[i] * (py - y[corner[i]]) - ey[i] * (px - x[corner[i]]);
                inside = side * cross >= -slack[i];
            }
            if (inside) return 1;
        }
    }
    return 0;
}

/* floor and ceil of a float within a few pixels of the screen (its int conversion exact), without a libm call so
 * that the first loop below vectorizes. */
static inline float floor_near(float v) { float i = (float)(int)v; return i > v ? i - 1.0f : i; }
static inline float ceil_near(float v) { float i = (float)(int)v; return i < v ? i + 1.0f : i; }

#define BLOCK 256

/* keep (4, T): 1 where face k of tetrahedron t may make a fragment and its chunk's facing[chunk * 4 + k] is set
 * (chunk = t >> chunk_shift). m: the view-projection's rows x, y and w (12 floats); offsets: corner j's clip x, y,
 * w less the centre's (3 x 4 floats). Per block of tetrahedra, a branch-free loop projects the corners and bounds
 * their pixel centres, then a second tests the faces of those with any. */
void small_faces(int64_t count, const float *cx, const float *cy, const float *cz, const float *m,
                 const float *offsets, const int32_t *faces, int width, int height, float margin, int max_span,
                 float min_w, const uint8_t *facing, int chunk_shift, uint8_t *keep) {
    const float half_w = (float)width / 2.0f, half_h = (float)height / 2.0f;
    /* Boxes are clamped this far off screen before rounding: every clamped box holds the same pixel centres
     * (none, where it was wholly off screen) as the box itself. */
    const float low = -2.0f, high_x = (float)width + 2.0f, high_y = (float)height + 2.0f;
    float X[4][BLOCK], Y[4][BLOCK], first_x[BLOCK], first_y[BLOCK], span_x[BLOCK], span_y[BLOCK];
    int near[BLOCK];
    memset(keep, 0, (size_t)(4 * count));
    for (int64_t t0 = 0; t0 < count; t0 += BLOCK) {
        int size = count - t0 < BLOCK ? (int)(count - t0) : BLOCK;
        for (int i = 0; i < size; i++) {
            int64_t t = t0 + i;
            float row0 = m[0] * cx[t] + m[1] * cy[t] + m[2] * cz[t] + m[3];
            float row1 = m[4] * cx[t] + m[5] * cy[t] + m[6] * cz[t] + m[7];
            float row2 = m[8] * cx[t] + m[9] * cy[t] + m[10] * cz[t] + m[11];
            int close = 0;
            for (int j = 0; j < 4; j++) {
                float w = row2 + offsets[8 + j];
                close |= w <= min_w;
                float inverse = 1.0f / (w <= min_w ? 1.0f : w);
                X[j][i] = ((row0 + offsets[j]) * inverse + 1.0f) * half_w;
                Y[j][i] = ((row1 + offsets[4 + j]) * inverse + 1.0f) * half_h;
            }
            near[i] = close;
            float lo_x = min2(min2(X[0][i], X[1][i]), min2(X[2][i], X[3][i]));
            float hi_x = max2(max2(X[0][i], X[1][i]), max2(X[2][i], X[3][i]));
            float lo_y = min2(min2(Y[0][i], Y[1][i]), min2(Y[2][i], Y[3][i]));
            float hi_y = max2(max2(Y[0][i], Y[1][i]), max2(Y[2][i], Y[3][i]));
            lo_x = min2(max2(lo_x, low), high_x), hi_x = min2(max2(hi_x, low), high_x);
            lo_y = min2(max2(lo_y, low), high_y), hi_y = min2(max2(hi_y, low), high_y);
            first_x[i] = max2(ceil_near(lo_x - margin - 0.5f), 0.0f);
            first_y[i] = max2(ceil_near(lo_y - margin - 0.5f), 0.0f);
            span_x[i] = min2(floor_near(hi_x + margin - 0.5f), (float)(width - 1)) - first_x[i] + 1.0f;
            span_y[i] = min2(floor_near(hi_y + margin - 0.5f), (float)(height - 1)) - first_y[i] + 1.0f;
        }
        for (int i = 0; i < size; i++) {
            int64_t t = t0 + i;
            int untested = near[i] || span_x[i] > (float)max_span || span_y[i] > (float)max_span;
            if (!untested && (span_x[i] <= 0.0f || span_y[i] <= 0.0f)) continue; /* no pixel centre: kept 0 */
            const uint8_t *f = facing + 4 * (t >> chunk_shift);
            float x[4] = {X[0][i], X[1][i], X[2][i], X[3][i]}, y[4] = {Y[0][i], Y[1][i], Y[2][i], Y[3][i]};
            for (int k = 0; k < 4; k++)
                keep[k * count + t] = f[k] &&
                    (untested || covers(x, y, faces, k, first_x[i], first_y[i], span_x[i], span_y[i], margin));
        }
    }
}
