// Evaluates the GLSL distance estimator and normal at given points, so tests
// can hold the GLSL twin against the numpy twin.

#include "sierpinski.glsl"
layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer Points { real points[]; };
layout(std430, binding = 1) writeonly buffer Results { real results[]; };  // d, nx, ny, nz

uniform int u_n;
uniform int u_shape;
uniform int u_count;

void main() {
    int i = int(gl_GlobalInvocationID.x);
    if (i >= u_count) return;
    real3 p = real3(points[3 * i], points[3 * i + 1], points[3 * i + 2]);
    real3 nrm = nSierpinski(p, u_n);
    results[4 * i] = sdSierpinski(p, u_n, u_shape);
    results[4 * i + 1] = nrm.x;
    results[4 * i + 2] = nrm.y;
    results[4 * i + 3] = nrm.z;
}
