// Screen-space ambient occlusion: one full-screen pass over the main pass's
// distance buffer (t along each pixel's unit ray, +inf on a miss) and face
// codes (the normal). For each surface pixel, u_samples points in the
// hemisphere over its normal, within u_radius world units, are projected back
// onto the screen; a point lies behind what that pixel shows, within
// u_radius of this surface (the range check: a far foreground object does
// not occlude), counts as occluded. ao = 1 - occluded / samples, 1 on misses.
// Blind to what the screen does not show: points off screen or behind the eye
// count as open.
//
// Prepended by renderers/raster_lit.py: MAX_SSAO_SAMPLES, NORMAL_CODES.
uniform sampler2D u_distance;
uniform sampler2D u_code;
uniform vec3 u_normals[NORMAL_CODES];       // code -> normal (code 0: none)
uniform vec3 u_eye;
uniform vec3 u_forward;
uniform vec3 u_right;
uniform vec3 u_up;
uniform vec2 u_tan;                         // tan(fov / 2) * aspect, tan(fov / 2)
uniform float u_pixel_angle;                // 2 tan(fov / 2) / height: a pixel's width per unit distance
uniform float u_radius;
uniform int u_samples;
uniform vec3 u_kernel[MAX_SSAO_SAMPLES];   // tangent space (z along the normal), |k| <= 1
layout(location = 0) out float out_ao;

// Lift the sample origin off the surface, and let a point count as behind a
// surface only past this many pixel footprints: a flat surface must not
// occlude itself through the half-pixel offset between a sample point and
// the centre of the pixel it lands in.
const float NORMAL_OFFSET_PIXELS = 2.0;
const float DEPTH_BIAS_PIXELS = 1.0;

vec3 rayDirection(vec2 fragment) {
    vec2 ndc = fragment / vec2(textureSize(u_distance, 0)) * 2.0 - 1.0;
    return normalize(u_forward + ndc.x * u_tan.x * u_right + ndc.y * u_tan.y * u_up);
}

// Interleaved gradient noise (Jimenez 2014): a per-pixel rotation of the
// kernel about the normal, so neighbours sample different directions.
float noiseAngle(vec2 fragment) {
    return 6.28318530718 * fract(52.9829189 * fract(dot(fragment, vec2(0.06711056, 0.00583715))));
}

// An orthonormal basis around a unit normal (Duff et al. 2017).
void tangents(vec3 n, out vec3 b1, out vec3 b2) {
    float s = n.z >= 0.0 ? 1.0 : -1.0;
    float a = -1.0 / (s + n.z);
    float b = n.x * n.y * a;
    b1 = vec3(1.0 + s * n.x * n.x * a, s * b, -s * n.x);
    b2 = vec3(b, s + n.y * n.y * a, -n.y);
}

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    float t = texelFetch(u_distance, pixel, 0).r;
    int code = int(texelFetch(u_code, pixel, 0).r * 255.0 + 0.5);
    if (code == 0 || isinf(t)) {
        out_ao = 1.0;
        return;
    }
    vec3 n = u_normals[code];
    vec3 p = u_eye + rayDirection(gl_FragCoord.xy) * t;
    p += n * (NORMAL_OFFSET_PIXELS * u_pixel_angle * t);
    vec3 b1, b2;
    tangents(n, b1, b2);
    float angle = noiseAngle(gl_FragCoord.xy);
    vec3 t1 = cos(angle) * b1 + sin(angle) * b2;
    vec3 t2 = -sin(angle) * b1 + cos(angle) * b2;
    vec2 size = vec2(textureSize(u_distance, 0));
    int occluded = 0;
    for (int i = 0; i < u_samples; ++i) {
        vec3 k = u_kernel[i];
        vec3 s = p + (t1 * k.x + t2 * k.y + n * k.z) * u_radius;
        vec3 v = s - u_eye;
        float z = dot(v, u_forward);
        if (z <= 0.0) continue;  // behind the eye: unseen
        vec2 ndc = vec2(dot(v, u_right), dot(v, u_up)) / (z * u_tan);
        if (any(greaterThan(abs(ndc), vec2(1.0)))) continue;  // off screen: unseen
        ivec2 at = clamp(ivec2(floor((ndc * 0.5 + 0.5) * size)), ivec2(0), ivec2(size) - 1);
        float shown = texelFetch(u_distance, at, 0).r;
        if (isinf(shown)) continue;  // nothing drawn there: open
        float reach = length(v);
        vec3 q = u_eye + v / reach * shown;  // the surface shown along the sample's ray
        if (shown < reach - DEPTH_BIAS_PIXELS * u_pixel_angle * reach && distance(q, p) < u_radius) occluded += 1;
    }
    out_ao = 1.0 - float(occluded) / float(u_samples);
}
