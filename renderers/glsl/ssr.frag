// Screen-space reflections: one full-screen pass after the colour pass, an
// approximation of trace's mirror rays. For each tetrahedron pixel its mirror
// ray is stepped across the main pass's distance buffer (t along each pixel's
// unit ray, +inf on a miss); the first sample that lies behind what the screen
// shows there, by less than its step (the thickness the buffer cannot know),
// takes that pixel's colour as what the mirror sees. A ray that leaves the
// screen, goes behind the eye or finds nothing sees the sky (the environment).
// Then REFLECTIVITY of it is mixed in, as mixReflection does with radiance.
// One bounce only: the screen holds first surfaces, not what they mirror.
// Blind to what the screen does not show (off screen, or hidden behind a
// nearer surface).
//
// Prepended by renderers/raster/lit.py: NORMAL_CODES, GROUND_CODE, REFLECTIVITY, SKY_RGB, SSR_STEPS.
uniform sampler2D u_colour;    // the colour pass: rgb, face code / 255 in alpha
uniform sampler2D u_distance;
uniform vec3 u_normals[NORMAL_CODES];  // code -> normal (code 0: none)
uniform vec3 u_eye;
uniform vec3 u_forward;
uniform vec3 u_right;
uniform vec3 u_up;
uniform vec2 u_tan;            // tan(fov / 2) * aspect, tan(fov / 2)
uniform float u_pixel_angle;   // 2 tan(fov / 2) / height: a pixel's width per unit distance
layout(location = 0) out vec4 out_colour;

// Steps of this many pixel footprints (at the sample's distance from the eye),
// starting off the surface by a few: the same face must not mirror itself.
const float STEP_PIXELS = 1.5;
const float START_PIXELS = 3.0;

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 here = texelFetch(u_colour, pixel, 0);
    out_colour = here;
    int code = int(here.a * 255.0 + 0.5);
    if (code == 0 || code == GROUND_CODE) return;  // the sky and the ground do not reflect
    vec2 size = vec2(textureSize(u_distance, 0));
    float t = texelFetch(u_distance, pixel, 0).r;
    vec2 ndc = gl_FragCoord.xy / size * 2.0 - 1.0;
    vec3 d = normalize(u_forward + ndc.x * u_tan.x * u_right + ndc.y * u_tan.y * u_up);
    vec3 n = u_normals[code];
    vec3 p = u_eye + d * t;
    vec3 r = reflect(d, n);
    vec3 seen = SKY_RGB;
    float s = START_PIXELS * u_pixel_angle * t;
    for (int i = 0; i < SSR_STEPS; ++i) {
        vec3 v = p + r * s - u_eye;
        float z = dot(v, u_forward);
        if (z <= 0.0) break;  // behind the eye: unseen
        vec2 at_ndc = vec2(dot(v, u_right), dot(v, u_up)) / (z * u_tan);
        if (any(greaterThan(abs(at_ndc), vec2(1.0)))) break;  // off screen: unseen
        ivec2 at = clamp(ivec2(floor((at_ndc * 0.5 + 0.5) * size)), ivec2(0), ivec2(size) - 1);
        float shown = texelFetch(u_distance, at, 0).r;
        float reach = length(v);
        float step = STEP_PIXELS * u_pixel_angle * reach;
        if (!isinf(shown) && shown < reach && reach - shown < 2.0 * step) {
            seen = texelFetch(u_colour, at, 0).rgb;
            break;
        }
        s += step;
    }
    out_colour = vec4(mix(here.rgb, seen, REFLECTIVITY), here.a);
}
