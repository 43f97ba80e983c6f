// Evaluates the min-of-N DE (scenes/glsl/min_of_n.glsl) and its nearest
// tetrahedron's normal at given points, one point per invocation (PACKET 1),
// so tests can hold it against scenes/de.py's nearest_tetrahedron.

#include "sierpinski.glsl"
#include "min_of_n.glsl"
layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer Points { real points[]; };
layout(std430, binding = 1) writeonly buffer Results { real results[]; };  // d, nx, ny, nz

uniform int u_count;

void main() {
    int i = int(gl_GlobalInvocationID.x);
    if (i >= u_count) return;
    real x = points[3 * i], y = points[3 * i + 1], z = points[3 * i + 2];
    real nx, ny, nz;
    nMinOfNP(x, y, z, nx, ny, nz);
    results[4 * i] = sdMinOfNP(x, y, z);
    results[4 * i + 1] = nx;
    results[4 * i + 2] = ny;
    results[4 * i + 3] = nz;
}
