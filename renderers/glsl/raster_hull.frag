// raster's occlusion test: the depth test runs before the shader (into a
// framebuffer with no colour attachment, depth writes off), so the shader runs
// only where a hull's fragment is nearer than what the earlier waves drew, and
// marks its subtree seen.
layout(early_fragment_tests) in;
layout(std430, binding = 0) buffer Seen { uint seen[]; };
flat in uint v_subtree;

void main() {
    seen[v_subtree] = 1u;
}
