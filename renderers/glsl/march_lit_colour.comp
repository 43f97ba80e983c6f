// The lit march's colour, a pass of its own after march_lit.comp (which stays
// float32 for the browser's copy, compare/demo/webgl.py): each pixel's status
// and radiance planes through scenes/glsl/shade.glsl's rule (the twin of
// scenes.shade), in double as the host's rule is; with GLOW, a miss shows
// GLOW_SKY + GLOW_RGB * exp(-glow / GLOW_WIDTH) (the exponential in float:
// GLSL has no double one). renderers/march/lit.py prepends the planes' layout
// (PLANE_*), shade.glsl's constants and the glow's.

#include "shade.glsl"
layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer Result { float result[]; };
layout(std430, binding = 1) writeonly buffer Colour { uint colour[]; };

uniform int u_count;  // pixels

float plane(int k, int pixel) { return result[k * u_count + pixel]; }

void main() {
    int pixel = int(gl_GlobalInvocationID.x);
    if (pixel >= u_count) return;
    int status = int(plane(PLANE_STATUS, pixel));
#if DOF
    if (status == 0) status = 1;  // out of focus a pinhole miss can show the object: the lens rays' mean radiance
#endif
    dvec3 value = dvec3(plane(PLANE_RADIANCE, pixel), plane(PLANE_RADIANCE + 1, pixel), plane(PLANE_RADIANCE + 2, pixel));
    uvec3 rgb = pixelColour(status, value);
#if GLOW
    if (status == 0) rgb = quantise(GLOW_SKY + GLOW_RGB * double(exp(-plane(PLANE_GLOW, pixel) / float(GLOW_WIDTH))));
#endif
    colour[pixel] = packRGBA8(rgb, 0u);
}
