// peer-glsl-march: the textbook full-screen sphere tracer of the same DE
// (sdSierpinski, face planes), as a user would write it. One ray per pixel
// centre from the eye at t = 0, one fixed loop of u_max_steps, the hit rule of
// renderers/march.py (DE < u_eps * t), a miss once t passes u_far, and normals
// by central differences of six DE samples. No bounding volume, no passes:
// renderers/peers/glsl_march.py refuses step counts that would reach
// llvmpipe's loop budget.

#include "sierpinski.glsl"
uniform vec3 u_eye;
uniform vec3 u_forward;
uniform vec3 u_right;
uniform vec3 u_up;
uniform float u_tan_half_fov;
uniform ivec2 u_size;
uniform int u_n;
uniform int u_max_steps;
uniform float u_eps;     // eps * pixel angle: hit when DE < u_eps * t
uniform float u_far;     // |eye| + circumradius: nothing lies farther
uniform float u_normal_h;  // central-difference step, in units of t

layout(location = 0) out vec4 out_hit;     // t, status, steps
layout(location = 1) out vec4 out_normal;

const float MISS = 0.0, HIT = 1.0, UNRESOLVED = 2.0;

float de(vec3 p) { return sdSierpinski(p, u_n, SHAPE_PLANES); }

void main() {
    float col = gl_FragCoord.x - 0.5, row = float(u_size.y) - (gl_FragCoord.y + 0.5);
    float aspect = float(u_size.x) / float(u_size.y);
    float x = ((col + 0.5) / float(u_size.x) * 2.0 - 1.0) * u_tan_half_fov * aspect;
    float y = (1.0 - (row + 0.5) / float(u_size.y) * 2.0) * u_tan_half_fov;
    vec3 dir = normalize(u_forward + x * u_right + y * u_up);

    float t = 0.0, status = UNRESOLVED;
    int steps = 0;
    for (int i = 0; i < u_max_steps; i++) {
        float d = de(u_eye + t * dir);
        steps++;
        if (d < u_eps * t) { status = HIT; break; }
        t += d;
        if (t > u_far) { status = MISS; break; }
    }
    out_hit = vec4(status == HIT ? t : 1.0 / 0.0, status, float(steps), 0.0);
    out_normal = vec4(0.0);
    if (status == HIT) {
        vec3 p = u_eye + t * dir;
        vec2 h = vec2(u_normal_h * t, 0.0);
        vec3 g = vec3(de(p + h.xyy) - de(p - h.xyy), de(p + h.yxy) - de(p - h.yxy), de(p + h.yyx) - de(p - h.yyx));
        out_normal = vec4(length(g) > 0.0 ? normalize(g) : -dir, 1.0);
    }
}
