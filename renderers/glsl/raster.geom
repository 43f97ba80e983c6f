// The face normal from the triangle's own corners: shared vertices carry no
// single normal, and interpolated normals would round the tetrahedra's edges.
layout(triangles) in;
layout(triangle_strip, max_vertices = 3) out;
in vec3 v_world[];
flat out vec3 g_normal;

void main() {
    vec3 normal = normalize(cross(v_world[1] - v_world[0], v_world[2] - v_world[0]));
    for (int k = 0; k < 3; k++) {
        g_normal = normal;
        gl_Position = gl_in[k].gl_Position;
        EmitVertex();
    }
    EndPrimitive();
}
