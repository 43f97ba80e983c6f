in vec3 in_position;
uniform mat4 u_view_projection;
out vec3 v_world;

void main() {
    v_world = in_position;
    gl_Position = u_view_projection * vec4(in_position, 1.0);
}
