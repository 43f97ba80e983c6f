// The live raster's vertex stage (GLSL ES 3.00): one tetrahedron's four faces
// (12 corners, VERTICES[FACE_CORNERS[k]] of scenes/sierpinski.py), drawn once
// per instance: tetrahedron t of level n is level 0 scaled by its scale (2^-n)
// and moved by its offset, so corner c is offset + scale * VERTICES[c]. Both are
// dyadic fractions and the corners are +-1, so the sum is exact in float32:
// each vertex is the mesh's own (gpu_arrays) bit for bit.

in vec3 in_corner;    // VERTICES[c]
in float in_face;     // k: the face this corner belongs to (face k is opposite corner k)
in vec4 in_instance;  // offset xyz, scale
uniform mat4 u_view_projection;
flat out vec4 v_instance;
flat out int v_face;

void main() {
    v_instance = in_instance;
    v_face = int(in_face);
    gl_Position = u_view_projection * vec4(in_instance.xyz + in_instance.w * in_corner, 1.0);
}
