// The live raster's fragment stage (GLSL ES 3.00): the planes the live marcher's
// bare scene writes (webgl.TARGETS' first three targets), so the same display
// draws both and the same readback judges both. Depth is the distance along the
// pixel centre's unit ray (the camera convention of scenes/camera.py, as
// live.frag aims its rays) to the plane of the fragment's face: face k of a
// tetrahedron with offset o and scale s holds the points p with
// dot(VERTICES[k], p) = dot(VERTICES[k], o) - s, so
// t = (s + dot(V_k, eye - o)) / -dot(V_k, dir). The normal is FACE_NORMALS[k]
// and the colour scenes.scene.radiance's Lambert under LIVE_LIGHT.
// LIVE_CORNERS and LIVE_FACE_NORMALS are defined by compare/demo/webgl.py.

uniform vec3 u_eye;
uniform vec3 u_forward;
uniform vec3 u_right;
uniform vec3 u_up;
uniform float u_tan_half_fov;
uniform ivec2 u_size;
flat in vec4 v_instance;
flat in int v_face;

layout(location = 0) out vec4 out_hit;       // depth, status, steps, ground
layout(location = 1) out vec4 out_normal;    // normal xyz, glow
layout(location = 2) out vec4 out_radiance;  // radiance rgb, ao

void main() {
    const vec3 corners[4] = LIVE_CORNERS;
    const vec3 normals[4] = LIVE_FACE_NORMALS;
    float aspect = float(u_size.x) / float(u_size.y);
    float x = (gl_FragCoord.x / float(u_size.x) * 2.0 - 1.0) * u_tan_half_fov * aspect;
    float y = (gl_FragCoord.y / float(u_size.y) * 2.0 - 1.0) * u_tan_half_fov;
    vec3 dir = normalize(u_forward + x * u_right + y * u_up);
    vec3 v = corners[v_face];
    float t = (v_instance.w + dot(v, u_eye - v_instance.xyz)) / -dot(v, dir);
    vec3 normal = normals[v_face];
    vec3 value = ALBEDO * (AMBIENT + (1.0 - AMBIENT) * clamp(dot(normal, LIVE_LIGHT), 0.0, 1.0));
    out_hit = vec4(t, 1.0, 0.0, 0.0);
    out_normal = vec4(normal, 0.0);
    out_radiance = vec4(value, 1.0);
}
