// Main pass of the lit scene. As raster.frag: the face code of the draw
// (k + 1) / 255 for face k of every tetrahedron, GROUND_CODE / 255 for the
// ground; the distance along the pixel's unit ray from the window depth.
// With SHADOWS, also whether the surface point sees each light, looked up in
// that light's shadow map (one channel per light, 1 lit, 0 blocked).
//
// Prepended by renderers/raster_lit.py: MAX_LIGHTS, SHADOWS (0 or 1),
// SHADOW_BIAS_TEXELS, SHADOW_BIAS_SLOPE, SHADOW_MAX_SLOPE, SHADOW_EDGE_ON_COS.
uniform float u_face_code;
uniform vec3 u_normal;      // the draw's one normal (a face direction, or the ground's up)
uniform vec3 u_depth;       // near * far, far - near, near
uniform float u_reversed;   // 1: window depth 1 at near (reversed-Z); 0: GL's 0 at near
uniform vec4 u_pixel;       // x = fc.x * u_pixel.x - u_pixel.y, y = fc.y * u_pixel.z - u_pixel.w
in vec3 v_world;
layout(location = 0) out float out_face;
layout(location = 1) out float out_t;
layout(location = 2) out vec4 out_visible;

#if SHADOWS
uniform int u_lights;
uniform sampler2D u_shadow_maps[MAX_LIGHTS];
uniform mat4 u_light_view_projection[MAX_LIGHTS];
uniform vec3 u_light_positions[MAX_LIGHTS];
// A shadow texel's width per unit of distance from its light: 2 tan(fov / 2) / texels.
uniform float u_texel_angle[MAX_LIGHTS];

// 1 if this fragment sees light k, 0 if something nearer the light covers it.
float seesLight(int k) {
    vec3 toLight = u_light_positions[k] - v_world;
    float d = length(toLight);
    float cosine = dot(u_normal, toLight) / d;
    // The light in the face's plane (it is, for whole face directions of this
    // scene: the plane offsets are dyadic), up to float32 rounding of the
    // fragment's position: the ray to the light runs along the face, just
    // outside its solid, as trace's offset shadow ray does. The map has no
    // texel of a face it sees edge-on, and Lambert gives the face no light
    // either way, so only the shadow mask sees this choice: lit.
    if (abs(cosine) <= SHADOW_EDGE_ON_COS) return 1.0;
    // Every face bounds a closed tetrahedron: turned away from the light, the
    // ray to it enters that tetrahedron at once. Exact, and no map needed.
    if (cosine < 0.0) return 0.0;
    vec4 clip = u_light_view_projection[k] * vec4(v_world, 1.0);
    if (clip.w <= 0.0) return 1.0;  // behind the light: every occluder is in front of it
    vec2 ndc = clip.xy / clip.w;
    // Outside the frustum: outside every occluder's shadow (the frustum holds
    // them all and their shadow on the ground), unless its angle was capped.
    if (any(greaterThan(abs(ndc), vec2(1.0)))) return 1.0;
    ivec2 size = textureSize(u_shadow_maps[k], 0);
    ivec2 texel = clamp(ivec2(floor((ndc * 0.5 + 0.5) * vec2(size))), ivec2(0), size - 1);
    float occluder = texelFetch(u_shadow_maps[k], texel, 0).r;
    // The map holds the surface's distance at the texel's centre, up to half a
    // texel diagonal from this fragment's light ray: on a surface at angle
    // theta to the light that moves the distance by up to 0.71 texel x
    // tan(theta). The bias is that (SLOPE), plus a constant share of a texel
    // (TEXELS) for the centre's interpolation, in world units at distance d.
    float slope = min(sqrt(max(1.0 - cosine * cosine, 0.0)) / cosine, SHADOW_MAX_SLOPE);
    float bias = d * u_texel_angle[k] * (SHADOW_BIAS_TEXELS + SHADOW_BIAS_SLOPE * slope);
    return d - bias > occluder ? 0.0 : 1.0;
}
#endif

void main() {
    out_face = u_face_code;
    float z = gl_FragCoord.z;
    float view = u_reversed > 0.5 ? u_depth.x / (z * u_depth.y + u_depth.z)
                                  : u_depth.x / ((u_depth.y + u_depth.z) - z * u_depth.y);
    vec2 xy = vec2(gl_FragCoord.x * u_pixel.x - u_pixel.y, gl_FragCoord.y * u_pixel.z - u_pixel.w);
    out_t = view * sqrt(1.0 + dot(xy, xy));
    vec4 visible = vec4(1.0);
#if SHADOWS
    for (int k = 0; k < MAX_LIGHTS; ++k) {
        if (k < u_lights) visible[k] = seesLight(k);
    }
#endif
    out_visible = visible;
}
