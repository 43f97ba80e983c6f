/* trace's compiled kernel: Embree's C API called directly, rays made where they are cast.
 *
 * sk_primary  - one camera ray per pixel, made here by the arithmetic of
 *               scenes.Camera.directions (float64, then float32), cast with
 *               rtcIntersect1; depth, normal, status, the face code and (in the
 *               bare scene, where it depends on the face alone) the colour
 *               written straight into the Frame's arrays. Early-outs: a tile whose rays
 *               all miss the level-0 hull's sphere makes no ray, and each row
 *               casts only the columns of the hull's image (widened); where that
 *               image cannot be bounded (the eye inside the hull, a corner of it
 *               behind the eye), a ray that misses the hull's sphere or planes is
 *               not cast.
 * sk_cast     - closest hits of given float32 rays (the lit scene's rays).
 * sk_occluded - any-hit queries of given float32 rays (shadow, AO rays).
 * sk_shade    - the colour: scenes.shade's quantisation of linear radiance.
 * sk_probe    - one ray's raw RTCRayHit, for the layout check in kernel.py.
 * sk_memory_monitor - an RTCMemoryMonitorFunction (rtcSetDeviceMemoryMonitorFunction)
 *               counting the bytes an Embree device holds, and its peak.
 *
 * Work is shared by `threads` POSIX threads (the caller's one of them) taking
 * blocks from one atomic counter; no thread outlives a call, so nothing is
 * left running across fork(). Compiled with -ffp-contract=off: every
 * operation rounds as numpy's does, so the rays and depths equal numpy's bit
 * for bit.
 */
#include <math.h>
#include <pthread.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>

#include "embree4.h"

_Static_assert(sizeof(struct RTCRay) == 48, "RTCRay is 48 bytes");
_Static_assert(sizeof(struct RTCHit) == 48, "RTCHit is 48 bytes (aligned 16)");
_Static_assert(sizeof(struct RTCRayHit) == 96, "RTCRayHit is 96 bytes");

/* What every cast needs: Embree's two single-ray queries and the scene. */
struct sk_tracer {
  rtc_intersect1_fn intersect1;
  rtc_occluded1_fn occluded1;
  void *scene;
};

/* scenes.Camera: eye, the float64 basis (forward, right, up), tan(fov / 2), size. */
struct sk_pinhole {
  double eye[3], forward[3], right[3], up[3];
  double tan_half_fov;
  int32_t width, height;
};

/* ---- a parallel loop over blocks ---------------------------------------- */

typedef void (*sk_work_fn)(void *ctx, long first, long last);

struct sk_loop {
  sk_work_fn work;
  void *ctx;
  long count, block;
  long next; /* the next block's first index, taken atomically */
};

static void *sk_worker(void *arg) {
  struct sk_loop *loop = arg;
  for (;;) {
    long first = __atomic_fetch_add(&loop->next, loop->block, __ATOMIC_RELAXED);
    if (first >= loop->count) return NULL;
    long last = first + loop->block < loop->count ? first + loop->block : loop->count;
    loop->work(loop->ctx, first, last);
  }
}

/* Run work over [0, count) in blocks on `threads` threads; the caller is one of them. */
static void sk_parallel(sk_work_fn work, void *ctx, long count, long block, int threads) {
  struct sk_loop loop = {work, ctx, count, block > 0 ? block : 1, 0};
  enum { MAX_THREADS = 256 };
  pthread_t ids[MAX_THREADS];
  int started = 0;
  if (threads > MAX_THREADS) threads = MAX_THREADS;
  long blocks = (count + loop.block - 1) / loop.block;
  if (threads > blocks) threads = (int)blocks;
  for (int k = 1; k < threads; k++)
    if (pthread_create(&ids[started], NULL, sk_worker, &loop) == 0) started++;
  sk_worker(&loop); /* a thread that failed to start leaves its share to the others */
  for (int k = 0; k < started; k++) pthread_join(ids[k], NULL);
}

/* ---- camera rays -------------------------------------------------------- */

/* Image-plane coordinates of pixel centres as scenes.Camera._xy computes them. */
static double sk_x(const struct sk_pinhole *c, int j) {
  return (((double)j + 0.5) / c->width * 2.0 - 1.0) * c->tan_half_fov * c->width / c->height;
}

static double sk_y(const struct sk_pinhole *c, int i) {
  return (1.0 - ((double)i + 0.5) / c->height * 2.0) * c->tan_half_fov;
}

/* Camera._all_directions, ((f + x r) + y u) / sqrt((1 + x^2) + y^2) then float32, with the
 * column terms (col: f + x r, then 1 + x^2) and the row terms (y u, y^2) hoisted. */
static inline void sk_direction(const double *col, const double yu[3], double y2, float dir[3]) {
  const double scale = 1.0 / sqrt(col[3] + y2);
  for (int k = 0; k < 3; k++) dir[k] = (float)((col[k] + yu[k]) * scale);
}

/* The column terms of every column (4 doubles each), or NULL without memory. */
static double *sk_columns(const struct sk_pinhole *c) {
  double *column = malloc(4 * sizeof(double) * (size_t)c->width);
  for (int j = 0; column && j < c->width; j++) {
    const double x = sk_x(c, j);
    for (int k = 0; k < 3; k++) column[4 * j + k] = c->forward[k] + x * c->right[k];
    column[4 * j + 3] = 1.0 + x * x;
  }
  return column;
}

static void sk_row_terms(const struct sk_pinhole *c, long i, double yu[3], double *y2) {
  const double y = sk_y(c, (int)i);
  for (int k = 0; k < 3; k++) yu[k] = y * c->up[k];
  *y2 = y * y;
}

/* ---- primary rays ------------------------------------------------------- */

/* Whether the ray o + t d (t >= 0) meets the convex hull {x : n_k . x <= h_k, k < 4}
 * (planes as 4 x (n, h)); the caller widens h so that the test can only err
 * towards casting. */
static inline int sk_meets_hull(const double *hull, const float o[3], const float d[3]) {
  /* First the sphere through the hull's corners (hull[16]: its radius squared, centred on
   * the origin): no division, and most missing rays miss it too. */
  double b = o[0] * (double)d[0] + o[1] * (double)d[1] + o[2] * (double)d[2];
  double dd = (double)d[0] * d[0] + (double)d[1] * d[1] + (double)d[2] * d[2];
  double c = (double)o[0] * o[0] + (double)o[1] * o[1] + (double)o[2] * o[2] - hull[16];
  if (c > 0.0 && (b > 0.0 || b * b < dd * c)) return 0;
  double near = 0.0, far = INFINITY;
  for (int k = 0; k < 4; k++) {
    const double *plane = hull + 4 * k;
    double num = plane[3] - (plane[0] * o[0] + plane[1] * o[1] + plane[2] * o[2]);
    double den = plane[0] * d[0] + plane[1] * d[1] + plane[2] * d[2];
    if (den == 0.0) {
      if (num < 0.0) return 0;
    } else if (den > 0.0) {
      double t = num / den;
      if (t < far) far = t;
    } else {
      double t = num / den;
      if (t > near) near = t;
    }
  }
  return near <= far;
}

struct sk_primary_job {
  const struct sk_tracer *tracer;
  const struct sk_pinhole *camera;
  const float *normal_of_code; /* 5 x 3: row 0 no hit, row k + 1 face k */
  const double *hull;          /* 4 planes (n, h) every hit lies inside, then the radius^2 of a sphere; or NULL */
  const double *column;        /* per column j: f + x_j r (3), 1 + x_j^2 */
  float *depth, *normal;
  uint8_t *status, *code;
  uint8_t *cast_mask; /* 1 where the pixel's ray was handed to Embree; NULL (a frame's) writes none */
  const uint8_t *rgb_of_code; /* 5 x 3: each code's colour (the bare scene's depends on the face alone); or NULL */
  uint8_t *rgb;               /* the colour written with the hit, where rgb_of_code is given */
  const long *spans;  /* per row, the columns [first, last) whose rays may meet the hull; or NULL */
  long cast;          /* rays handed to Embree, summed atomically */
};

/* Pixel p: its ray made, cast unless `test` and it misses the hull, its depth, normal, status and code
 * written. Returns whether it was cast. */
static inline int sk_primary_pixel(const struct sk_primary_job *job, const float org[3], long p, const double *col,
                                    const double yu[3], double y2, int test) {
  float dir[3];
  sk_direction(col, yu, y2, dir);
  uint8_t code = 0;
  const int cast = !test || sk_meets_hull(job->hull, org, dir);
  if (cast) {
    struct RTCRayHit rh;
    rtc_init_rayhit(&rh, org, dir, 1e37f);
    job->tracer->intersect1(job->tracer->scene, &rh, NULL);
    if (rh.hit.primID != RTC_INVALID_GEOMETRY_ID) {
      /* trace.common.surface_hits: tfar times |d32| in float64, then float32 */
      double length = sqrt((double)dir[0] * dir[0] + (double)dir[1] * dir[1] + (double)dir[2] * dir[2]);
      job->depth[p] = (float)((double)rh.ray.tfar * length);
      code = (uint8_t)((rh.hit.primID & 3u) + 1u);
    }
  }
  if (!code) job->depth[p] = INFINITY;
  if (job->cast_mask) job->cast_mask[p] = (uint8_t)cast;
  memcpy(job->normal + 3 * p, job->normal_of_code + 3 * code, 3 * sizeof(float));
  if (job->rgb) memcpy(job->rgb + 3 * p, job->rgb_of_code + 3 * code, 3);
  job->status[p] = code != 0; /* HIT 1, MISS 0 */
  job->code[p] = code;
  return cast;
}

/* Camera rays go in square tiles, so neighbouring rays walk the same BVH nodes:
 * about equal to rows on the default view, up to 1.04x on a close one (n = 10). */
enum { SK_TILE = 16 };

static double sk_angle(const double a[3], const double b[3]) {
  double dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  double c = dot / sqrt((a[0] * a[0] + a[1] * a[1] + a[2] * a[2]) * (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]));
  return acos(c > 1.0 ? 1.0 : (c < -1.0 ? -1.0 : c));
}

/* Whether every pixel ray of the tile rows [i0, i1) x columns [j0, j1) misses the hull's
 * sphere (centred on the origin, radius^2 hull[16]): the cone of directions around the
 * tile's centre that holds its corner pixels (and so, a cone being convex, every pixel
 * between) stays clear of the cone the sphere fills, with 1e-6 rad to spare. */
static int sk_tile_misses_sphere(const struct sk_primary_job *job, long i0, long i1, long j0, long j1) {
  const struct sk_pinhole *c = job->camera;
  const double distance = sqrt(c->eye[0] * c->eye[0] + c->eye[1] * c->eye[1] + c->eye[2] * c->eye[2]);
  const double radius = sqrt(job->hull[16]);
  if (distance <= radius * (1.0 + 1e-9)) return 0; /* the eye inside the sphere */
  double corner[4][3], centre[3] = {0.0, 0.0, 0.0};
  const long rows[2] = {i0, i1 - 1}, cols[2] = {j0, j1 - 1};
  for (int k = 0; k < 4; k++) {
    double yu[3], y2;
    sk_row_terms(c, rows[k / 2], yu, &y2);
    for (int a = 0; a < 3; a++) {
      corner[k][a] = job->column[4 * cols[k % 2] + a] + yu[a];
      centre[a] += corner[k][a] / sqrt(corner[k][0] * corner[k][0] + corner[k][1] * corner[k][1] +
                                       corner[k][2] * corner[k][2]);
    }
  }
  double spread = 0.0;
  for (int k = 0; k < 4; k++) {
    double angle = sk_angle(centre, corner[k]);
    if (angle > spread) spread = angle;
  }
  const double towards[3] = {-c->eye[0], -c->eye[1], -c->eye[2]};
  return sk_angle(centre, towards) > asin(radius / distance) + spread + 1e-6;
}

/* Pixels [p, p + count) written as misses without a ray made. */
static void sk_misses(const struct sk_primary_job *job, long p, long count) {
  if (count <= 0) return;
  for (long k = 0; k < count; k++) {
    job->depth[p + k] = INFINITY;
    memcpy(job->normal + 3 * (p + k), job->normal_of_code, 3 * sizeof(float)); /* row 0: no hit */
    if (job->rgb) memcpy(job->rgb + 3 * (p + k), job->rgb_of_code, 3);
  }
  memset(job->status + p, 0, count);
  memset(job->code + p, 0, count);
  if (job->cast_mask) memset(job->cast_mask + p, 0, count);
}

/* ---- the hull's rows ---------------------------------------------------- */

/* The hull's image, row by row: where every corner of the hull lies in front of the eye, the hull
 * projects to the convex hull of its four corners' images, so the rays of a row that meet it are
 * the columns of one interval. Each row's interval is taken over the band of image rows within
 * SK_SPAN_MARGIN rows of it and widened by SK_SPAN_MARGIN columns each way: a ray that hits the
 * level lies inside the hull by HULL_MARGIN (1e-4), ~100x more than its float32 rounding moves it,
 * so its exact ray meets the hull and its pixel lies inside the exact image, which the margins
 * hold against the rounding of this arithmetic (~1e-15 of a pixel's ~1e-3). Inside an interval every
 * ray is cast without a test of its own; outside, none is. */
enum { SK_SPAN_MARGIN = 1 };

/* The hull's four corners, each the meeting point of three of its planes (Cramer's rule). */
static void sk_hull_corners(const double *hull, double corner[4][3]) {
  for (int m = 0; m < 4; m++) {
    const double *p[3];
    for (int k = 0, used = 0; k < 4; k++)
      if (k != m) p[used++] = hull + 4 * k;
    const double det = p[0][0] * (p[1][1] * p[2][2] - p[1][2] * p[2][1]) -
                       p[0][1] * (p[1][0] * p[2][2] - p[1][2] * p[2][0]) +
                       p[0][2] * (p[1][0] * p[2][1] - p[1][1] * p[2][0]);
    for (int a = 0; a < 3; a++) {
      double q[3][3];
      for (int r = 0; r < 3; r++)
        for (int k = 0; k < 3; k++) q[r][k] = k == a ? p[r][3] : p[r][k];
      corner[m][a] = (q[0][0] * (q[1][1] * q[2][2] - q[1][2] * q[2][1]) -
                      q[0][1] * (q[1][0] * q[2][2] - q[1][2] * q[2][0]) +
                      q[0][2] * (q[1][0] * q[2][1] - q[1][1] * q[2][0])) / det;
    }
  }
}

/* Row i's interval: the image-plane x range of the corners' convex hull over the band of image
 * y in [ylo, yhi], from its edges (every pair of corners: the hull of four points is bounded by
 * some of them, the rest lie inside) cut by the band, and the corners inside the band. */
static int sk_band_range(const double im[4][2], double ylo, double yhi, double *xlo, double *xhi) {
  double lo = INFINITY, hi = -INFINITY;
  for (int a = 0; a < 4; a++) {
    if (im[a][1] >= ylo && im[a][1] <= yhi) {
      lo = fmin(lo, im[a][0]);
      hi = fmax(hi, im[a][0]);
    }
    for (int b = a + 1; b < 4; b++) {
      const double ys[2] = {ylo, yhi};
      for (int k = 0; k < 2; k++) {
        const double da = im[a][1] - ys[k], db = im[b][1] - ys[k];
        if ((da < 0.0) == (db < 0.0) || da == db) continue;
        const double x = im[a][0] + (im[b][0] - im[a][0]) * (da / (da - db));
        lo = fmin(lo, x);
        hi = fmax(hi, x);
      }
    }
  }
  *xlo = lo;
  *xhi = hi;
  return lo <= hi;
}

/* Each row's columns [spans[2 i], spans[2 i + 1]) whose rays may meet the hull; 0, or -1 where the
 * rows cannot be bounded so (the eye inside the hull, or a corner not in front of it). */
static int sk_hull_spans(const struct sk_pinhole *c, const double *hull, long *spans) {
  double corner[4][3], im[4][2];
  sk_hull_corners(hull, corner);
  const double scale = sqrt(hull[16]);
  for (int m = 0; m < 4; m++) {
    double q[3], depth = 0.0, x = 0.0, y = 0.0;
    for (int a = 0; a < 3; a++) q[a] = corner[m][a] - c->eye[a];
    for (int a = 0; a < 3; a++) {
      depth += q[a] * c->forward[a];
      x += q[a] * c->right[a];
      y += q[a] * c->up[a];
    }
    if (!(depth > 1e-6 * scale)) return -1;
    im[m][0] = x / depth;
    im[m][1] = y / depth;
  }
  const double per_x = c->tan_half_fov * c->width / c->height * 2.0 / c->width; /* image x per column */
  const double per_y = c->tan_half_fov * 2.0 / c->height;                      /* image y per row */
  for (long i = 0; i < c->height; i++) {
    const double y = sk_y(c, (int)i);
    double lo, hi;
    long first = 0, last = 0;
    if (sk_band_range(im, y - SK_SPAN_MARGIN * per_y, y + SK_SPAN_MARGIN * per_y, &lo, &hi)) {
      /* x_j = ((j + 0.5) / W * 2 - 1) tan W / H: j = (x / per_x) + W / 2 - 0.5 */
      const double jlo = floor(lo / per_x + c->width / 2.0 - 0.5) - SK_SPAN_MARGIN;
      const double jhi = ceil(hi / per_x + c->width / 2.0 - 0.5) + SK_SPAN_MARGIN + 1;
      first = jlo < 0.0 ? 0 : (jlo > c->width ? c->width : (long)jlo);
      last = jhi < (double)first ? first : (jhi > c->width ? c->width : (long)jhi);
    }
    spans[2 * i] = first;
    spans[2 * i + 1] = last;
  }
  return 0;
}

/* Tiles [first, last) of the image, numbered along rows of tiles; a tile that misses
 * the hull's sphere is written as misses without a ray made (a view that misses
 * everything: 2.0x faster, one thread; the default view at n = 6: 1.03x). */
static void sk_primary_tiles(void *ctx, long first, long last) {
  struct sk_primary_job *job = ctx;
  const struct sk_pinhole *c = job->camera;
  const float org[3] = {(float)c->eye[0], (float)c->eye[1], (float)c->eye[2]};
  const long across = (c->width + SK_TILE - 1) / SK_TILE;
  long cast = 0;
  for (long t = first; t < last; t++) {
    const long i0 = t / across * SK_TILE, j0 = t % across * SK_TILE;
    const long i1 = i0 + SK_TILE < c->height ? i0 + SK_TILE : c->height;
    const long j1 = j0 + SK_TILE < c->width ? j0 + SK_TILE : c->width;
    const int empty = job->hull && sk_tile_misses_sphere(job, i0, i1, j0, j1);
    for (long i = i0; i < i1; i++) {
      if (empty) {
        sk_misses(job, i * c->width + j0, j1 - j0);
        continue;
      }
      long ja = j0, jb = j1; /* the columns that may meet the hull */
      if (job->spans) {
        ja = job->spans[2 * i] > j0 ? job->spans[2 * i] : j0;
        jb = job->spans[2 * i + 1] < j1 ? job->spans[2 * i + 1] : j1;
        if (jb < ja) jb = ja;
        sk_misses(job, i * c->width + j0, ja - j0);
        sk_misses(job, i * c->width + jb, j1 - jb);
      }
      const int test = job->hull && !job->spans;
      double yu[3], y2;
      sk_row_terms(c, i, yu, &y2);
      for (long j = ja; j < jb; j++)
        cast += sk_primary_pixel(job, org, i * c->width + j, job->column + 4 * j, yu, y2, test);
    }
  }
  __atomic_fetch_add(&job->cast, cast, __ATOMIC_RELAXED);
}

/* The number of rays cast (the rest missed the hull), or -1 without memory for the column terms.
 * cast_mask (H x W bytes, or NULL): which pixels' rays were cast, for the bench's same-rays floor.
 * rows: with a hull, bound each row by the hull's image (else every ray is tested on its own).
 * rgb_of_code (5 x 3 bytes, or NULL): each code's colour, written into rgb (H x W x 3) with the hit. */
long sk_primary(const struct sk_tracer *tracer, const struct sk_pinhole *camera, const float *normal_of_code,
               const double *hull, int threads, float *depth, float *normal, uint8_t *status, uint8_t *code,
               uint8_t *cast_mask, int rows, const uint8_t *rgb_of_code, uint8_t *rgb) {
  double *column = sk_columns(camera);
  if (!column) return -1;
  long *spans = hull && rows ? malloc(2 * sizeof(long) * (size_t)camera->height) : NULL;
  if (spans && sk_hull_spans(camera, hull, spans) < 0) {
    free(spans); /* the per-ray test instead */
    spans = NULL;
  }
  struct sk_primary_job job = {tracer, camera, normal_of_code, hull, column, depth, normal,
                               status, code, cast_mask, rgb_of_code, rgb_of_code ? rgb : NULL, spans, 0};
  const long tiles = (long)((camera->width + SK_TILE - 1) / SK_TILE) * ((camera->height + SK_TILE - 1) / SK_TILE);
  sk_parallel(sk_primary_tiles, &job, tiles, 1, threads);
  free(spans);
  free(column);
  return job.cast;
}

/* The float32 directions sk_primary casts, (H, W, 3): for the test that holds them to numpy's. 0, or -1. */
int sk_directions(const struct sk_pinhole *camera, float *out) {
  double *column = sk_columns(camera);
  if (!column) return -1;
  for (long i = 0; i < camera->height; i++) {
    double yu[3], y2;
    sk_row_terms(camera, i, yu, &y2);
    for (int j = 0; j < camera->width; j++) sk_direction(column + 4 * j, yu, y2, out + 3 * (i * camera->width + j));
  }
  free(column);
  return 0;
}

/* ---- given rays --------------------------------------------------------- */

struct sk_rays_job {
  const struct sk_tracer *tracer;
  const float *org; long org_stride; /* 0: one origin for all */
  const float *dir;
  float tfar;
  float *out_tfar; int32_t *out_prim; uint8_t *out_blocked;
};

enum { SK_RAYS_BLOCK = 1024 };

static void sk_cast_block(void *ctx, long first, long last) {
  const struct sk_rays_job *job = ctx;
  struct RTCRayHit rh;
  for (long i = first; i < last; i++) {
    rtc_init_rayhit(&rh, job->org + i * job->org_stride, job->dir + 3 * i, job->tfar);
    job->tracer->intersect1(job->tracer->scene, &rh, NULL);
    job->out_tfar[i] = rh.ray.tfar;
    job->out_prim[i] = rh.hit.primID == RTC_INVALID_GEOMETRY_ID ? -1 : (int32_t)rh.hit.primID;
  }
}

/* Closest hits: tfar (unchanged on a miss) and primID (-1 on a miss), as embreex's run(output=1). */
void sk_cast(const struct sk_tracer *tracer, long count, const float *org, long org_stride, const float *dir,
             float tfar, int threads, float *out_tfar, int32_t *out_prim) {
  struct sk_rays_job job = {tracer, org, org_stride, dir, tfar, out_tfar, out_prim, NULL};
  sk_parallel(sk_cast_block, &job, count, SK_RAYS_BLOCK, threads);
}

static void sk_occluded_block(void *ctx, long first, long last) {
  const struct sk_rays_job *job = ctx;
  struct RTCRayHit rh;
  for (long i = first; i < last; i++) {
    rtc_init_rayhit(&rh, job->org + i * job->org_stride, job->dir + 3 * i, job->tfar);
    job->tracer->occluded1(job->tracer->scene, &rh.ray, NULL);
    job->out_blocked[i] = rh.ray.tfar < 0.0f; /* Embree 4 sets tfar to -inf when occluded */
  }
}

void sk_occluded(const struct sk_tracer *tracer, long count, const float *org, long org_stride, const float *dir,
                 float tfar, int threads, uint8_t *out_blocked) {
  struct sk_rays_job job = {tracer, org, org_stride, dir, tfar, NULL, NULL, out_blocked};
  sk_parallel(sk_occluded_block, &job, count, SK_RAYS_BLOCK, threads);
}

/* ---- colour ------------------------------------------------------------- */

struct sk_shade_job {
  const double *rows;        /* linear radiance, 3 per row */
  const uint8_t *row_of;     /* the row of each pixel; NULL: pixel p has row p */
  const uint8_t *status;
  const uint8_t *fixed;      /* 6 bytes: the miss colour, then the unresolved colour */
  const uint8_t *table;      /* with row_of: each row's colour, made once */
  uint8_t *rgb;
};

/* scenes.shade's rule for one radiance: round(clip(v, 0, 1) * 255) per channel
 * (rint: half to even, as np.round). */
static inline void sk_quantise(const double v[3], uint8_t out[3]) {
  for (int k = 0; k < 3; k++) {
    double c = v[k] < 0.0 ? 0.0 : (v[k] > 1.0 ? 1.0 : v[k]);
    out[k] = (uint8_t)rint(c * 255.0);
  }
}

/* The background on a miss (status 0), magenta where unresolved (2), else the pixel's radiance quantised. */
static void sk_shade_block(void *ctx, long first, long last) {
  const struct sk_shade_job *job = ctx;
  for (long p = first; p < last; p++) {
    uint8_t *out = job->rgb + 3 * p;
    uint8_t s = job->status[p];
    if (s == 0 || s == 2)
      memcpy(out, job->fixed + (s == 0 ? 0 : 3), 3);
    else if (job->row_of)
      memcpy(out, job->table + 3 * job->row_of[p], 3);
    else
      sk_quantise(job->rows + 3 * p, out);
  }
}

/* With row_of (at most 256 rows), each row is quantised once and pixels copy their row's colour. */
void sk_shade(const double *rows, long row_count, const uint8_t *row_of, const uint8_t *status, long count,
              const uint8_t *fixed, int threads, uint8_t *rgb) {
  uint8_t table[3 * 256];
  if (row_of)
    for (long r = 0; r < row_count && r < 256; r++) sk_quantise(rows + 3 * r, table + 3 * r);
  struct sk_shade_job job = {rows, row_of, status, fixed, table, rgb};
  sk_parallel(sk_shade_block, &job, count, 1 << 15, threads);
}

/* ---- layout check ------------------------------------------------------- */

/* One ray cast into a zeroed RTCRayHit followed by 64 guard bytes of 0xA5: the
 * caller reads the fields at this file's offsets and checks the guard. */
void sk_probe(const struct sk_tracer *tracer, const float org[3], const float dir[3], uint8_t *out, long out_size) {
  union {
    struct RTCRayHit rh;
    uint8_t bytes[sizeof(struct RTCRayHit) + 64];
  } __attribute__((aligned(64))) probe;
  memset(probe.bytes, 0xA5, sizeof probe.bytes);
  memset(&probe.rh, 0, sizeof probe.rh);
  rtc_init_rayhit(&probe.rh, org, dir, 1e37f);
  tracer->intersect1(tracer->scene, &probe.rh, NULL);
  memcpy(out, probe.bytes, out_size < (long)sizeof probe.bytes ? out_size : (long)sizeof probe.bytes);
}

/* ---- memory monitor ----------------------------------------------------- */

/* What an Embree device holds: Embree calls the monitor with +bytes before it
 * allocates (post false), -bytes after it frees or after an allocation that
 * failed; the build's threads call it at once, hence the atomics. */
struct sk_memory {
  int64_t held, peak, calls;
};

bool sk_memory_monitor(void *user, ssize_t bytes, bool post) {
  (void)post;
  struct sk_memory *m = user;
  int64_t held = __atomic_add_fetch(&m->held, (int64_t)bytes, __ATOMIC_RELAXED);
  __atomic_add_fetch(&m->calls, 1, __ATOMIC_RELAXED);
  int64_t peak = __atomic_load_n(&m->peak, __ATOMIC_RELAXED);
  while (held > peak && !__atomic_compare_exchange_n(&m->peak, &peak, held, true, __ATOMIC_RELAXED, __ATOMIC_RELAXED)) {
  }
  return true; /* never refuse an allocation: this only counts */
}
