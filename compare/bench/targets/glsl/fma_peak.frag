// Arithmetic peak of the GL implementation: every pixel runs u_iterations
// rounds of 4 independent vec4 fused multiply-adds (32 flops a round), with
// nothing else to wait for. Its time over the flops gives the fragment
// shaders' floating-point throughput, the ceiling a marcher can reach.
uniform int u_iterations;
out vec4 out_color;

void main() {
    vec4 a = vec4(gl_FragCoord.xy, 1.0, 2.0) * 1e-3, b = a + 0.1, c = a + 0.2, d = a + 0.3;
    const vec4 m = vec4(0.999), k = vec4(1e-4);
    for (int i = 0; i < u_iterations; i++) {
        a = fma(a, m, k); b = fma(b, m, k); c = fma(c, m, k); d = fma(d, m, k);
    }
    out_color = a + b + c + d;
}
