// Depth of field as a post-process blur from depth: an approximation of the
// thin lens, one full-screen pass over the pinhole view's colour and distance.
// A point at view depth z is seen through the lens as a disk of radius
// aperture * |1/focus - 1/z| in image-plane units (Camera.lens_rays: each
// lens point shifts it by aperture * point * (1/focus - 1/z)), its circle of
// confusion. Each pixel gathers the pinhole colours at its own circle's
// DOF_SAMPLES lens points (renderers.samplers.lens_points, as the lens rays
// use); a sample counts where its own circle reaches this pixel or it lies
// behind it (a sharp foreground does not bleed into what it hides, a blurred
// one does). Blind to what the pinhole view hides: a lens point sees around
// an occluder, this pass cannot.
//
// Prepended by renderers/raster/lit.py: DOF_SAMPLES, DOF_APERTURE, DOF_FOCUS.
uniform sampler2D u_colour;    // the colour pass: rgb, face code / 255 in alpha
uniform sampler2D u_distance;  // t along the pixel's unit ray (+inf on a miss)
uniform vec2 u_tan;            // tan(fov / 2) * aspect, tan(fov / 2)
uniform vec2 u_lens[DOF_SAMPLES];
layout(location = 0) out vec4 out_colour;

// Circle of confusion, in pixels, of texel `at` (its view depth from the distance along its ray).
float confusion(ivec2 at, vec2 size, out float z) {
    vec2 xy = ((vec2(at) + 0.5) / size * 2.0 - 1.0) * u_tan;
    float t = texelFetch(u_distance, at, 0).r;
    z = t / sqrt(1.0 + dot(xy, xy));
    float image = DOF_APERTURE * abs(1.0 / DOF_FOCUS - (isinf(t) ? 0.0 : 1.0 / z));
    return image / (2.0 * u_tan.y) * size.y;
}

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec2 size = vec2(textureSize(u_distance, 0));
    float z;
    float radius = confusion(pixel, size, z);
    vec3 total = vec3(0.0);
    float weight = 0.0;
    for (int k = 0; k < DOF_SAMPLES; k++) {
        vec2 offset = u_lens[k] * radius;
        ivec2 at = clamp(pixel + ivec2(round(offset)), ivec2(0), ivec2(size) - 1);
        float zq;
        float reach = confusion(at, size, zq);
        if (reach >= length(offset) || zq >= z) {
            total += texelFetch(u_colour, at, 0).rgb;
            weight += 1.0;
        }
    }
    vec4 here = texelFetch(u_colour, pixel, 0);
    out_colour = vec4(weight > 0.0 ? total / weight : here.rgb, here.a);
}
