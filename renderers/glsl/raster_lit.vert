// The lit scene's vertices: one mesh drawn instanced, each instance one copy
// of the tetrahedron on the grid (scenes.effects.tile_offsets), its offset an
// instance attribute; the ground is drawn once with a zero offset. Used by the
// main pass and by the shadow-map pass (each with its own view-projection).
in vec3 in_position;
in vec3 in_offset;
uniform mat4 u_view_projection;
out vec3 v_world;

void main() {
    v_world = in_position + in_offset;
    gl_Position = u_view_projection * vec4(v_world, 1.0);
}
