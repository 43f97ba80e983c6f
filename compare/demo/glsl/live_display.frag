// The live view's picture (GLSL ES 3.00) from the marcher's float planes:
// scenes.shade's colours (radiance clamped, BACKGROUND on a miss, magenta
// where unresolved), march_lit's glow added to misses (LIVE_GLOW), or the
// primary steps per pixel on the server heatmap's log scale and colormap
// (0 steps black, u_max_steps the top). compare/demo/webgl.py defines the
// LIVE_ constants from the Python values.

uniform highp sampler2D u_hit;       // depth, status, steps, ground
uniform highp sampler2D u_normal;    // normal xyz, glow
uniform highp sampler2D u_radiance;  // radiance rgb, ao
uniform int u_view;                  // 0 shaded, 1 steps per pixel
uniform float u_max_steps;

out vec4 out_color;

const float MISS = 0.0, HIT = 1.0;

vec3 colormap(float t) {
    float at = clamp(t, 0.0, 1.0) * float(LIVE_COLORMAP_SAMPLES - 1);
    int k = min(int(floor(at)), LIVE_COLORMAP_SAMPLES - 2);
    vec3 samples[LIVE_COLORMAP_SAMPLES] = LIVE_COLORMAP;
    return mix(samples[k], samples[k + 1], at - float(k));
}

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);
    vec4 hit = texelFetch(u_hit, texel, 0);
    float status = hit.y, steps = hit.z;
    if (u_view == 1) {
        float t = log(1.0 + steps) / log(1.0 + max(u_max_steps, 1.0));
        out_color = vec4(steps <= 0.0 ? vec3(0.0) : colormap(t), 1.0);
        return;
    }
    vec3 color;
    if (status == HIT) {
        color = texelFetch(u_radiance, texel, 0).rgb;
    } else if (status == MISS) {
        color = LIVE_BACKGROUND;
#if LIVE_GLOW
        color += LIVE_GLOW_RGB * exp(-texelFetch(u_normal, texel, 0).w / LIVE_GLOW_WIDTH);
#endif
    } else {
        color = LIVE_UNRESOLVED;
    }
    out_color = vec4(clamp(color, 0.0, 1.0), 1.0);
}
