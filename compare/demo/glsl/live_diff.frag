// The live pair's status difference (GLSL ES 3.00), on the GPU: the status
// planes of the marcher's and the raster's hit targets, pixel by pixel, in
// compare.maps' status colours (both hit grey, both miss black, march only red,
// raster only blue, unresolved magenta). compare/demo/webgl.py defines the colours.

uniform highp sampler2D u_march;   // the marcher's target 0: depth, status, steps, ground
uniform highp sampler2D u_raster;  // the raster's target 0, the same planes
out vec4 out_color;

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);
    float march = texelFetch(u_march, texel, 0).y;
    float raster = texelFetch(u_raster, texel, 0).y;
    vec3 color;
    if (march == 2.0) color = DIFF_UNRESOLVED;
    else if (march == 1.0 && raster == 1.0) color = DIFF_AGREE_HIT;
    else if (march == 1.0) color = DIFF_MARCH_ONLY;
    else if (raster == 1.0) color = DIFF_RASTER_ONLY;
    else color = DIFF_AGREE_MISS;
    out_color = vec4(color, 1.0);
}
