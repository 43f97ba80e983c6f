flat in vec3 g_normal;
layout(location = 0) out vec4 out_normal;

void main() {
    out_normal = vec4(g_normal, 1.0);
}
