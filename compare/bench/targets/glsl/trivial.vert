// The rasterizer's ceiling: the same triangles through the cheapest pipeline
// (no geometry shader, no normals), a constant fragment.
in vec3 in_position;
uniform mat4 u_view_projection;

void main() {
    gl_Position = u_view_projection * vec4(in_position, 1.0);
}
