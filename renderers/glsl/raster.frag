// Every tetrahedron is a translated copy of level 0, so face k of any of them
// has normal FACE_NORMALS[k]: the mesh is drawn as four groups, one per k, and
// the fragment writes the group's colour (scenes/glsl/shade.glsl, the twin of
// scenes.shade, from the group's normal) with its code k + 1 in the alpha (0
// is the clear: no surface, the background's colour), which the host turns
// back into FACE_NORMALS[k] exactly.
//
// It also writes the distance along the pixel's unit ray: view depth from the
// window depth (the inverse of the projection's depth mapping), times
// sqrt(1 + x^2 + y^2), x and y the pixel centre's image-plane coordinates.
// The clear is +inf (no surface).
#include "shade.glsl"

uniform uint u_code;        // k + 1 for face k
uniform vec3 u_normal;      // FACE_NORMALS[k], as the host's float32 table holds it
uniform vec3 u_depth;       // near * far, far - near, near
uniform float u_reversed;   // 1: window depth 1 at near (reversed-Z); 0: GL's 0 at near
uniform vec4 u_pixel;       // x = fc.x * u_pixel.x - u_pixel.y, y = fc.y * u_pixel.z - u_pixel.w
layout(location = 0) out vec4 out_colour;
layout(location = 1) out float out_t;

void main() {
    out_colour = unormRGBA8(pixelColour(1, lambertRadiance(dvec3(u_normal))), u_code);
    float z = gl_FragCoord.z;
    float view = u_reversed > 0.5 ? u_depth.x / (z * u_depth.y + u_depth.z)
                                  : u_depth.x / ((u_depth.y + u_depth.z) - z * u_depth.y);
    vec2 xy = vec2(gl_FragCoord.x * u_pixel.x - u_pixel.y, gl_FragCoord.y * u_pixel.z - u_pixel.w);
    out_t = view * sqrt(1.0 + dot(xy, xy));
}
