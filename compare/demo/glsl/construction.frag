// Sphere tracing of sdConstruction (construction.glsl) for the fold
// animation: one ray per pixel centre, the camera convention of
// scenes/camera.py, float precision, one pass (at most ~12 loop iterations
// per step, far below llvmpipe's 65535 loop budget; see renderers/march.py).
#include "construction.glsl"

uniform vec3 u_eye;
uniform vec3 u_forward;
uniform vec3 u_right;
uniform vec3 u_up;
uniform float u_tan_half_fov;
uniform ivec2 u_size;
uniform float u_eps;      // hit when DE < u_eps * t
uniform float u_radius;   // everything drawn lies inside this sphere about the origin
uniform int u_max_steps;

layout(location = 0) out vec4 out_hit;     // t, status (0 miss, 1 hit), steps
layout(location = 1) out vec4 out_normal;

// Central differences on a tetrahedron of offsets: four DE calls, and
// the faces are flat, so the blur is confined to a few pixels at edges.
vec3 construction_normal(vec3 p, float h) {
    const vec2 k = vec2(1.0, -1.0);
    return normalize(k.xyy * sdConstruction(p + k.xyy * h) + k.yyx * sdConstruction(p + k.yyx * h) +
                     k.yxy * sdConstruction(p + k.yxy * h) + k.xxx * sdConstruction(p + k.xxx * h));
}

void main() {
    float col = gl_FragCoord.x - 0.5, row = float(u_size.y) - (gl_FragCoord.y + 0.5);
    float aspect = float(u_size.x) / float(u_size.y);
    float x = ((col + 0.5) / float(u_size.x) * 2.0 - 1.0) * u_tan_half_fov * aspect;
    float y = (1.0 - (row + 0.5) / float(u_size.y) * 2.0) * u_tan_half_fov;
    vec3 dir = normalize(u_forward + x * u_right + y * u_up);

    out_hit = vec4(1.0 / 0.0, 0.0, 0.0, 0.0);
    out_normal = vec4(0.0);
    float b = dot(u_eye, dir);
    float h = b * b - (dot(u_eye, u_eye) - u_radius * u_radius);
    if (h < 0.0) return;
    float t = max(0.0, -b - sqrt(h)), t_end = -b + sqrt(h);
    if (t_end < 0.0) return;
    float d = 1e30;
    int steps = 0;
    bool hit = false;
    for (; steps < u_max_steps; steps++) {
        d = sdConstruction(u_eye + t * dir);
        if (d < u_eps * t) { hit = true; break; }
        t += d;
        if (t > t_end) break;
    }
    // Out of steps right by the surface (grazing rays): call it a hit, an
    // animation has no use for the marcher's magenta "unresolved".
    if (!hit && steps >= u_max_steps && d < 16.0 * u_eps * t) hit = true;
    if (!hit) { out_hit = vec4(1.0 / 0.0, 0.0, float(steps), 0.0); return; }
    out_hit = vec4(t, 1.0, float(steps), 0.0);
    out_normal = vec4(construction_normal(u_eye + t * dir, max(1e-5, 0.5 * u_eps * t)), 1.0);
}
