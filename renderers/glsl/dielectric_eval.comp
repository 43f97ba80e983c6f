// Evaluates scenes/glsl/lighting.glsl's dielectric() on given rays, so tests
// can hold the GLSL twin against scenes.lighting.dielectric: per point a unit
// direction and a unit outward normal; out the reflectance, the refracted
// direction and whether the ray enters. Precision as the loader's `real`.

#include "lighting.glsl"
layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer Points { real points[]; };  // dx, dy, dz, nx, ny, nz
layout(std430, binding = 1) writeonly buffer Results { real results[]; };  // R, tx, ty, tz, entering

uniform int u_count;
uniform float u_ior;

void main() {
    int i = int(gl_GlobalInvocationID.x);
    if (i >= u_count) return;
    real3 d = real3(points[6 * i], points[6 * i + 1], points[6 * i + 2]);
    real3 n = real3(points[6 * i + 3], points[6 * i + 4], points[6 * i + 5]);
    real3 refracted;
    bool entering;
    results[5 * i] = dielectric(d, n, real(u_ior), refracted, entering);
    results[5 * i + 1] = refracted.x;
    results[5 * i + 2] = refracted.y;
    results[5 * i + 3] = refracted.z;
    results[5 * i + 4] = entering ? real(1) : real(0);
}
