/* The Embree floor: Embree called natively on the camera's rays, nothing else
 * (embree_floor: every camera ray; embree_floor_rays: the rays trace's kernel casts).
 *
 * The plainest C loop a user of Embree would write for one frame: rays made
 * where they are cast (float32 pinhole arithmetic), one rtcIntersect1 each,
 * rows shared by OpenMP threads, the hit distance and primitive written out.
 * No conversion, no normals, no colour: what trace's kernel pays beyond this
 * is its own cost. Declarations: renderers/trace/csrc/embree4.h.
 */
#include <math.h>
#include <omp.h>
#include <stdint.h>

#include "embree4.h"

/* eye, forward, right, up (3 each) and tan(fov / 2), as scenes.Camera has them. */
struct floor_camera {
  double eye[3], forward[3], right[3], up[3];
  double tan_half_fov;
  int32_t width, height;
};

void embree_floor(rtc_intersect1_fn intersect1, void *scene, const struct floor_camera *c, int threads,
                  float *tfar, int32_t *prim) {
  const float org[3] = {(float)c->eye[0], (float)c->eye[1], (float)c->eye[2]};
  const float aspect = (float)c->width / (float)c->height, t = (float)c->tan_half_fov;
  float f[3], r[3], u[3];
  for (int k = 0; k < 3; k++) {
    f[k] = (float)c->forward[k];
    r[k] = (float)c->right[k];
    u[k] = (float)c->up[k];
  }
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
  for (int i = 0; i < c->height; i++) {
    const float y = (1.0f - (i + 0.5f) / c->height * 2.0f) * t;
    struct RTCRayHit rh;
    for (int j = 0; j < c->width; j++) {
      const float x = ((j + 0.5f) / c->width * 2.0f - 1.0f) * t * aspect;
      float d[3];
      for (int k = 0; k < 3; k++) d[k] = f[k] + x * r[k] + y * u[k];
      const float inv = 1.0f / sqrtf(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
      for (int k = 0; k < 3; k++) d[k] *= inv;
      rtc_init_rayhit(&rh, org, d, INFINITY);
      intersect1(scene, &rh, NULL);
      const long p = (long)i * c->width + j;
      tfar[p] = rh.ray.tfar;
      prim[p] = rh.hit.geomID == RTC_INVALID_GEOMETRY_ID ? -1 : (int32_t)rh.hit.primID;
    }
  }
}

/* The same-rays floor: Embree on given rays, nothing else. The caller hands the
 * exact float32 directions trace's kernel casts (one origin for all), in the
 * order its tiles cast them, with its tfar; one rtcIntersect1 each, blocks of
 * rays shared by OpenMP threads, the hit distance and primitive written out. */
void embree_floor_rays(rtc_intersect1_fn intersect1, void *scene, const float org[3], long count, const float *dir,
                       float tfar_init, int threads, float *tfar, int32_t *prim) {
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
  for (long i = 0; i < count; i++) {
    struct RTCRayHit rh;
    rtc_init_rayhit(&rh, org, dir + 3 * i, tfar_init);
    intersect1(scene, &rh, NULL);
    tfar[i] = rh.ray.tfar;
    prim[i] = rh.hit.geomID == RTC_INVALID_GEOMETRY_ID ? -1 : (int32_t)rh.hit.primID;
  }
}
