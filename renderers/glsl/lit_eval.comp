// Evaluates the lit scene's DE and the orbit trap at given points, so tests
// can hold the GLSL twins against scenes/lit_de.py and scenes.de.orbit_trap.

#include "sierpinski.glsl"
#include "lighting.glsl"
#include "lit_scene.glsl"
layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer Points { float points[]; };
layout(std430, binding = 1) writeonly buffer Results { float results[]; };  // d, onGround, trap xyz

uniform int u_count;

void main() {
    int i = int(gl_GlobalInvocationID.x);
    if (i >= u_count) return;
    real3 p = real3(points[3 * i], points[3 * i + 1], points[3 * i + 2]);
    bool onGround;
    real tetra;
    real3 local;
    results[5 * i] = sceneDE(p, onGround, tetra, local);
    results[5 * i + 1] = onGround ? 1.0 : 0.0;
    real3 trap = orbitTrapSierpinski(p, N_LEVEL);
    results[5 * i + 2] = trap.x;
    results[5 * i + 3] = trap.y;
    results[5 * i + 4] = trap.z;
}
