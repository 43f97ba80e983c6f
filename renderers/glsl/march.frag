// Sphere tracing of the folding DE: one ray per pixel centre, the camera
// convention of scenes/camera.py, in `real` precision.
uniform real3 u_eye;
uniform real3 u_forward;
uniform real3 u_right;
uniform real3 u_up;
uniform real u_tan_half_fov;
uniform ivec2 u_size;
uniform int u_n;
uniform int u_shape;
uniform int u_max_steps;
uniform real u_eps;          // hit when DE < u_eps * t: a fraction of the pixel footprint
uniform real u_step_factor;  // < 1 is safer, > 1 overshoots
uniform real u_max_dist;     // <= 0: stop where the ray leaves the circumsphere
uniform real u_radius;       // circumsphere of the object

layout(location = 0) out vec4 out_hit;     // t, status, steps, closest DE seen
layout(location = 1) out vec4 out_normal;

const float MISS = 0.0, HIT = 1.0, UNRESOLVED = 2.0;

void main() {
    // gl_FragCoord is bottom-up; the convention counts rows from the top.
    real col = real(gl_FragCoord.x - 0.5), row = real(u_size.y) - real(gl_FragCoord.y + 0.5);
    real aspect = real(u_size.x) / real(u_size.y);
    real x = ((col + real(0.5)) / real(u_size.x) * real(2) - real(1)) * u_tan_half_fov * aspect;
    real y = (real(1) - (row + real(0.5)) / real(u_size.y) * real(2)) * u_tan_half_fov;
    real3 dir = normalize(u_forward + x * u_right + y * u_up);

    out_hit = vec4(1.0 / 0.0, MISS, 0.0, 1.0 / 0.0);
    out_normal = vec4(0.0);
    // Only the circumsphere can hold surface: march from where the ray enters it.
    real b = dot(u_eye, dir);
    real h = b * b - (dot(u_eye, u_eye) - u_radius * u_radius);
    if (h < real(0)) return;
    h = sqrt(h);
    real t = max(real(0), -b - h);
    real t_end = -b + h;
    if (u_max_dist > real(0)) t_end = min(t_end, u_max_dist);
    if (t_end < real(0)) return;

    real closest = real(1e30);
    float status = UNRESOLVED;
    int steps = 0;
    while (steps < u_max_steps) {
        real d = sdSierpinski(u_eye + t * dir, u_n, u_shape);
        steps++;
        closest = min(closest, d);
        if (d < u_eps * t) { status = HIT; break; }
        real t_next = t + d * u_step_factor;
        if (t_next > t_end) { status = MISS; break; }
        if (t_next <= t) break;  // the step is lost in t's rounding: unresolved
        t = t_next;
    }
    out_hit = vec4(status == HIT ? float(t) : 1.0 / 0.0, status, float(steps), float(closest));
    if (status == HIT) out_normal = vec4(vec3(nSierpinski(u_eye + t * dir, u_n)), 1.0);
}
