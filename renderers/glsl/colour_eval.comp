// Evaluates scenes/glsl/shade.glsl's colour rule on given inputs, so tests can
// hold the GLSL twin against scenes.shade: per point a normal, a status and,
// where its last value is 1, a radiance to quantise instead of the Lambert one.

#include "shade.glsl"
layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer Points { double points[]; };  // nx, ny, nz, status, r, g, b, given
layout(std430, binding = 1) writeonly buffer Results { double results[]; };  // r, g, b (0..255)

uniform int u_count;

void main() {
    int i = int(gl_GlobalInvocationID.x);
    if (i >= u_count) return;
    int at = 8 * i;
    dvec3 normal = dvec3(points[at], points[at + 1], points[at + 2]);
    dvec3 given = dvec3(points[at + 4], points[at + 5], points[at + 6]);
    uvec3 rgb = pixelColour(int(points[at + 3]), points[at + 7] > 0.5LF ? given : lambertRadiance(normal));
    for (int c = 0; c < 3; c++) results[3 * i + c] = double(rgb[c]);
}
