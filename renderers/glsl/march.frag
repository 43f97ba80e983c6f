// Sphere tracing of the folding DE: one ray per pixel centre, the camera
// convention of scenes/camera.py, in `real` precision.
//
// A march may span several passes (renderers/march.py): llvmpipe stops every
// loop of a shader invocation once all loops together have run 65535 times,
// which would cut the fold loop short and turn the DE wrong. Each pass marches
// at most u_pass_steps steps, then hands (t, status, steps, closest) to the next
// through its outputs; a ray still MARCHING after u_max_steps is UNRESOLVED.
uniform real3 u_eye;
uniform real3 u_forward;
uniform real3 u_right;
uniform real3 u_up;
uniform real u_tan_half_fov;
uniform ivec2 u_size;
uniform int u_n;
uniform int u_shape;
uniform int u_max_steps;     // over all passes
uniform int u_pass_steps;    // this pass
uniform bool u_first;        // no earlier pass to resume from
uniform real u_eps;          // hit when DE < u_eps * t: a fraction of the pixel footprint
uniform real u_step_factor;  // < 1 is safer, > 1 overshoots
uniform real u_max_dist;     // <= 0: stop where the ray leaves the circumsphere
uniform real u_radius;       // circumsphere of the object
uniform sampler2D u_prev_hit;     // the previous pass's outputs
uniform sampler2D u_prev_resume;
uniform sampler2D u_prev_normal;

layout(location = 0) out vec4 out_hit;     // t, status, steps, closest DE seen
layout(location = 1) out vec4 out_normal;
layout(location = 2) out vec4 out_resume;  // t split into float hi + lo, for the next pass

const float MISS = 0.0, HIT = 1.0, UNRESOLVED = 2.0, MARCHING = 3.0;

void main() {
    // gl_FragCoord is bottom-up; the convention counts rows from the top.
    real col = real(gl_FragCoord.x - 0.5), row = real(u_size.y) - real(gl_FragCoord.y + 0.5);
    real aspect = real(u_size.x) / real(u_size.y);
    real x = ((col + real(0.5)) / real(u_size.x) * real(2) - real(1)) * u_tan_half_fov * aspect;
    real y = (real(1) - (row + real(0.5)) / real(u_size.y) * real(2)) * u_tan_half_fov;
    real3 dir = normalize(u_forward + x * u_right + y * u_up);

    out_normal = vec4(0.0);
    out_resume = vec4(0.0);
    // Only the circumsphere can hold surface: march from where the ray enters it.
    real b = dot(u_eye, dir);
    real h = b * b - (dot(u_eye, u_eye) - u_radius * u_radius);
    real t_end = -b + sqrt(max(h, real(0)));
    if (u_max_dist > real(0)) t_end = min(t_end, u_max_dist);

    real t, closest;
    float status;
    int steps;
    if (u_first) {
        out_hit = vec4(1.0 / 0.0, MISS, 0.0, 1.0 / 0.0);
        if (h < real(0) || t_end < real(0)) return;
        t = max(real(0), -b - sqrt(h));
        closest = real(1e30);
        status = MARCHING;
        steps = 0;
    } else {
        ivec2 pixel = ivec2(gl_FragCoord.xy);
        vec4 prev = texelFetch(u_prev_hit, pixel, 0);
        vec4 resume = texelFetch(u_prev_resume, pixel, 0);
        out_hit = prev;
        if (prev.y != MARCHING) {  // decided in an earlier pass
            out_normal = texelFetch(u_prev_normal, pixel, 0);
            return;
        }
        status = MARCHING;
        steps = int(prev.z);
        closest = real(prev.w);
        t = real(resume.x) + real(resume.y);
    }

    int stop = min(u_max_steps, steps + u_pass_steps);
    while (steps < stop) {
        real d = sdSierpinski(u_eye + t * dir, u_n, u_shape);
        steps++;
        closest = min(closest, d);
        if (d < u_eps * t) { status = HIT; break; }
        real t_next = t + d * u_step_factor;
        if (t_next > t_end) { status = MISS; break; }
        if (t_next <= t) { status = UNRESOLVED; break; }  // the step is lost in t's rounding
        t = t_next;
    }
    if (status == MARCHING && steps >= u_max_steps) status = UNRESOLVED;  // out of steps
    out_hit = vec4(status == HIT ? float(t) : 1.0 / 0.0, status, float(steps), float(closest));
    float t_hi = float(t);
    out_resume = vec4(t_hi, float(t - real(t_hi)), 0.0, 0.0);
    if (status == HIT) out_normal = vec4(vec3(nSierpinski(u_eye + t * dir, u_n)), 1.0);
}
