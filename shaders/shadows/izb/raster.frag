#version 450 core
// Irregular z-buffer, step 2 (fragment): one light texel of a caster
// triangle's box (raster.geom); texels the triangle misses are dropped, the
// others' lists walked (walk.glsl). Nothing is written to the target.
// Only the triangle and its face come from the geometry stage; the edge
// functions are recomputed here (on llvmpipe no slower than 24 flat inputs).
#define IZB_READONLY
#include "shadows/common/cube.glsl"
#include "izb.glsl"
#ifdef IZB_ORTHO
#include "ortho.glsl"
#endif
#include "faces.glsl"
#include "triangle.glsl"
#include "walk.glsl"

flat in vec3 g_v[3];    // the triangle's vertices - light (IZB_ORTHO: world), metres
flat in int g_face;
#ifdef ALPHA_TESTED
flat in vec2 g_uv[3];   // an alpha-tested caster: the triangle's vertex uvs
#endif

void main()
{
    vec3 v[3] = g_v;
    vec3 edge[3];
    if (screen_edges(g_face, v, edge) && !touches(edge, gl_FragCoord.xy))
        return;
#ifdef ALPHA_TESTED
    walk_uv = g_uv;
#endif
    walk_texel(g_face, ivec2(gl_FragCoord.xy), v);
}
