/* The few parts of Embree 4's C API that trace's kernel and the bench's floor call.
 *
 * No Embree headers are installed here (embreex ships only its libembree4), so
 * these are declared from Embree 4's documented API (include/embree4/rtcore_ray.h,
 * rtcore_scene.h): the single-ray RTCRay / RTCHit / RTCRayHit structs, and the
 * signatures of rtcIntersect1 and rtcOccluded1, which are called through
 * function pointers taken from the library embreex itself loaded (so nothing is
 * linked here). renderers/trace/kernel.py checks this layout at run time against
 * embreex's own answers before it is used.
 */
#ifndef SIERPINSKI_EMBREE4_H
#define SIERPINSKI_EMBREE4_H

#include <stddef.h>
#include <stdint.h>

#define RTC_INVALID_GEOMETRY_ID ((unsigned int)-1)

struct __attribute__((aligned(16))) RTCRay {
  float org_x, org_y, org_z, tnear;
  float dir_x, dir_y, dir_z, time;
  float tfar;
  unsigned int mask, id, flags;
};

/* RTC_MAX_INSTANCE_LEVEL_COUNT is 1 in the default build; instPrimID exists when
 * Embree is built with instance arrays (4.3 and later by default). Declaring it
 * leaves room for it either way: the struct is 48 bytes with or without it. */
struct __attribute__((aligned(16))) RTCHit {
  float Ng_x, Ng_y, Ng_z;
  float u, v;
  unsigned int primID, geomID;
  unsigned int instID[1];
  unsigned int instPrimID[1];
};

struct RTCRayHit {
  struct RTCRay ray;
  struct RTCHit hit;
};

/* The arguments structs are passed as NULL: Embree's defaults. */
typedef void (*rtc_intersect1_fn)(void *scene, struct RTCRayHit *rayhit, void *args);
typedef void (*rtc_occluded1_fn)(void *scene, struct RTCRay *ray, void *args);

/* A ray as embreex sets it up (rtcore_scene.pyx, EmbreeScene.run): tnear 0, every
 * mask bit, time 0, no flags, hit ids invalid. */
static inline void rtc_init_rayhit(struct RTCRayHit *rh, const float org[3], const float dir[3], float tfar) {
  rh->ray.org_x = org[0]; rh->ray.org_y = org[1]; rh->ray.org_z = org[2];
  rh->ray.tnear = 0.0f;
  rh->ray.dir_x = dir[0]; rh->ray.dir_y = dir[1]; rh->ray.dir_z = dir[2];
  rh->ray.time = 0.0f;
  rh->ray.tfar = tfar;
  rh->ray.mask = 0xFFFFFFFFu;
  rh->ray.id = 0;
  rh->ray.flags = 0;
  rh->hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh->hit.primID = RTC_INVALID_GEOMETRY_ID;
  rh->hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
}

#endif
