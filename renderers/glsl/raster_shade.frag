// The lit raster's colour, one full-screen pass after the main pass (and the
// SSAO): at each pixel the main pass's surface, at its distance t along the
// pixel's ray (scenes/glsl/camera.glsl), lit by scenes/glsl/lighting.glsl's
// radianceAt and coloured by scenes/glsl/shade.glsl's rule: the twins of
// scenes.lighting.radiance and scenes.shade, in double (`real`) as the host
// computes, on the same inputs as the host's rule (the float32 distance, the
// float32 normal of the face code, visibility 0 or 1, the clipped ao). Writes
// the colour with the face code in the alpha.
//
// Prepended by renderers/raster/lit.py: the lighting's and the colour rule's
// constants, LIGHTS, SHADOWS and AO (0 or 1), GROUND_CODE and NORMAL_CODES.
#include "lighting.glsl"
#include "shade.glsl"
#include "camera.glsl"

uniform sampler2D u_code;       // face code / 255 (0: no surface)
uniform sampler2D u_distance;   // t along the pixel's unit ray
#if SHADOWS
uniform sampler2D u_visible;    // 1 where the point sees light k (channel k)
#endif
#if AO
uniform sampler2D u_ao;
#endif
uniform dvec3 u_normals[NORMAL_CODES];  // code -> normal
uniform dvec3 u_eye;
uniform dvec3 u_forward;
uniform dvec3 u_right;
uniform dvec3 u_up;
uniform double u_tan_half_fov;
uniform ivec2 u_size;
layout(location = 0) out vec4 out_colour;

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);  // rows from the bottom, as GL stores them
    int code = int(texelFetch(u_code, texel, 0).r * 255.0 + 0.5);
    int status = code == 0 ? 0 : 1;
    dvec3 value = dvec3(0.0LF);
    if (status == 1) {
        ivec2 pixel = ivec2(texel.x, u_size.y - 1 - texel.y);  // rows from the top, as the camera counts
        dvec3 ray = cameraRay(pixel, u_size, u_tan_half_fov, u_forward, u_right, u_up);
        dvec3 p = u_eye + ray * double(texelFetch(u_distance, texel, 0).r);
        double visibility[MAX_LIGHTS] = double[MAX_LIGHTS](1.0LF, 1.0LF, 1.0LF, 1.0LF);
#if SHADOWS
        vec4 seen = texelFetch(u_visible, texel, 0);
        for (int k = 0; k < LIGHTS; k++) visibility[k] = seen[k] > 0.5 ? 1.0LF : 0.0LF;
#endif
        double ao = 1.0LF;
#if AO
        ao = double(clamp(texelFetch(u_ao, texel, 0).r, 0.0, 1.0));
#endif
        value = radianceAt(p, u_normals[code], code == GROUND_CODE, LIGHTS, visibility, ao);
    }
    out_colour = unormRGBA8(pixelColour(status, value), uint(code));
}
