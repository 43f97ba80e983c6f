// raster's occlusion test (renderers/raster/occlusion.py): the subtrees'
// enlarged bounding tetrahedra, four corners each (corner i of subtree i / 4),
// their window depth moved toward the eye by u_depth_offset (clip z per w) so
// that each lies nearer than any fragment of its subtree by more than their
// depth rounding.
in vec3 in_position;
uniform mat4 u_view_projection;
uniform float u_depth_offset;
flat out uint v_subtree;

void main() {
    vec4 p = u_view_projection * vec4(in_position, 1.0);
    p.z += u_depth_offset * p.w;
    gl_Position = p;
    v_subtree = uint(gl_VertexID) / 4u;
}
