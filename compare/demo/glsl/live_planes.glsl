// The live marcher's stand-in for march_lit.comp's result buffer (GLSL ES 3.00):
// compare/demo/webgl.py puts it where the storage buffer was. One fragment is
// one pixel, so its planes are kept here, for live.frag to write to its
// render targets; store() keeps march_lit.comp's signature.
float g_planes[LIVE_PLANES];

void store(int plane, int pixel, float value) { g_planes[plane] = value; }

// The compute built-in gl_GlobalInvocationID of this fragment's pixel:
// column, then row from the top (gl_FragCoord counts rows from the bottom).
uvec3 liveInvocation() {
    return uvec3(uint(gl_FragCoord.x), uint(u_size.y) - 1u - uint(gl_FragCoord.y), 0u);
}
