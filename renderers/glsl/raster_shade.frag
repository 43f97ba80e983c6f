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
// constants, LIGHTS, SHADOWS, AO, ORBIT_TRAP and GLOW (0 or 1), GROUND_CODE and NORMAL_CODES, and with ORBIT_TRAP the
// level and grid of lit_scene.glsl (whose tileCell and trapAlbedo fold the surface point: march's trap).
#include "lighting.glsl"
#include "shade.glsl"
#include "camera.glsl"
#if ORBIT_TRAP || GLOW
#include "lit_scene.glsl"
#include "box.glsl"
#endif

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
#if DOF
uniform dvec2 u_lens_shift;  // this lens view's (Camera.lens_rays); u_eye is its lens point
#endif
layout(location = 0) out vec4 out_colour;

#if GLOW
// A missed pixel's closest approach to the tetrahedra: its ray sphere-traced with the DE (the twin of trace's
// closest_approach) to where it leaves the scene's box, or until it grazes the mesh within GLOW_HIT_PX of a pixel.
double closestApproach(dvec3 o, dvec3 d) {
    dvec3 lo = dvec3(-LIT_GROUND_HALF - 1e-3, LIT_GROUND_Y - 2e-3, -LIT_GROUND_HALF - 1e-3);
    dvec3 hi = dvec3(LIT_GROUND_HALF + 1e-3, LIT_BOX_HALF + 1e-3, LIT_GROUND_HALF + 1e-3);
    double end = boxExit(o, d, lo, hi), s = 0.0LF, closest = 1.0LF / 0.0LF;
    double footprint = GLOW_HIT_PX * 2.0LF * u_tan_half_fov / double(u_size.y);
    for (int i = 0; i < GLOW_MAX_STEPS; i++) {
        dvec3 local;
        double dist = tetraDE(o + s * d, local);
        closest = min(closest, dist);
        s += dist;
        if (dist < footprint * (s - dist) || s > end) break;
    }
    return closest;
}
#endif

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);  // rows from the bottom, as GL stores them
    int code = int(texelFetch(u_code, texel, 0).r * 255.0 + 0.5);
    int status = code == 0 ? 0 : 1;
    dvec3 value = dvec3(0.0LF);
    if (status == 1) {
        ivec2 pixel = ivec2(texel.x, u_size.y - 1 - texel.y);  // rows from the top, as the camera counts
#if DOF
        dvec3 ray = lensRay(pixel, u_size, u_tan_half_fov, u_lens_shift, u_forward, u_right, u_up);
#else
        dvec3 ray = cameraRay(pixel, u_size, u_tan_half_fov, u_forward, u_right, u_up);
#endif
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
#if ORBIT_TRAP
        // The surface point folded once (its tile's local coordinates), coloured by march's trap.
        if (code != GROUND_CODE) {
            dvec3 local;
            tileCell(p, local);
            value *= trapAlbedo(local) / ALBEDO;
        }
#endif
#if GLOW
    } else {  // a miss glows with how close its ray came (colour, not the background)
        ivec2 pixel = ivec2(texel.x, u_size.y - 1 - texel.y);
        double closest = closestApproach(u_eye, cameraRay(pixel, u_size, u_tan_half_fov, u_forward, u_right, u_up));
        value = SKY + GLOW_RGB * double(exp(-float(closest / GLOW_WIDTH)));
        status = 1;
#endif
    }
    out_colour = unormRGBA8(pixelColour(status, value), uint(code));
}
