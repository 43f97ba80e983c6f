// The live marcher's fragment stage (GLSL ES 3.00), after march_lit.comp as
// compare/demo/webgl.py translates it. LIVE_BARE 0: the lit scene, by
// march_lit.comp's own main (marchMain). LIVE_BARE 1: the bare scene check
// judges, the tetrahedron alone under scenes.scene's LIGHT: the same march()
// from the eye, tetrahedra only, to the tetrahedra's box, and the exact face
// normal. The planes go to four float render targets (webgl.TARGETS).

layout(location = 0) out vec4 out_hit;       // depth, status, steps, ground
layout(location = 1) out vec4 out_normal;    // normal xyz, glow
layout(location = 2) out vec4 out_radiance;  // radiance rgb, ao
layout(location = 3) out vec4 out_rays;      // shadow rays, mirror rays, shadow, visibility

#if LIVE_BARE
void bareMain() {
    ivec2 pixel = ivec2(liveInvocation().xy);
    // The camera convention (scenes/camera.py), as marchMain aims its rays.
    float aspect = float(u_size.x) / float(u_size.y);
    float x = ((float(pixel.x) + 0.5) / float(u_size.x) * 2.0 - 1.0) * u_tan_half_fov * aspect;
    float y = (1.0 - (float(pixel.y) + 0.5) / float(u_size.y) * 2.0) * u_tan_half_fov;
    vec3 dir = normalize(u_forward + x * u_right + y * u_up);
    float sEnd = boxExit(u_eye, dir, TETRA_LO, TETRA_HI);
    if (u_max_dist > 0.0) sEnd = min(sEnd, u_max_dist);
    Hit h;
    float status = march(u_eye, dir, 0.0, sEnd, false, false, h);
    vec3 normal = status == HIT ? nSierpinski(h.local, N_LEVEL) : vec3(0.0);
    // scenes.scene.radiance: Lambert from the directional LIGHT.
    vec3 value = ALBEDO * (AMBIENT + (1.0 - AMBIENT) * clamp(dot(normal, LIVE_LIGHT), 0.0, 1.0));
    store(PLANE_DEPTH, 0, status == MISS ? INF : h.s);
    store(PLANE_STATUS, 0, status);
    store(PLANE_STEPS, 0, float(h.steps));
    store(PLANE_NORMAL + 0, 0, normal.x);
    store(PLANE_NORMAL + 1, 0, normal.y);
    store(PLANE_NORMAL + 2, 0, normal.z);
    store(PLANE_RADIANCE + 0, 0, value.x);
    store(PLANE_RADIANCE + 1, 0, value.y);
    store(PLANE_RADIANCE + 2, 0, value.z);
    store(PLANE_AO, 0, 1.0);
}
#endif

void main() {
    for (int k = 0; k < LIVE_PLANES; k++) g_planes[k] = 0.0;
#if LIVE_BARE
    bareMain();
#else
    marchMain();
#endif
    out_hit = vec4(g_planes[PLANE_DEPTH], g_planes[PLANE_STATUS], g_planes[PLANE_STEPS], g_planes[PLANE_GROUND]);
    out_normal = vec4(g_planes[PLANE_NORMAL], g_planes[PLANE_NORMAL + 1], g_planes[PLANE_NORMAL + 2],
                      g_planes[PLANE_GLOW]);
    out_radiance = vec4(g_planes[PLANE_RADIANCE], g_planes[PLANE_RADIANCE + 1], g_planes[PLANE_RADIANCE + 2],
                        g_planes[PLANE_AO]);
    out_rays = vec4(g_planes[PLANE_SHADOW_RAYS], g_planes[PLANE_MIRROR_RAYS], g_planes[PLANE_SHADOW],
                    g_planes[PLANE_VISIBILITY]);
}
