// Irregular z-buffer: the storage shared by its stages (runtime/passes/shadows/izb.py).
//
// The light's "screen" is IZB_FACES layers of LIGHT_RES x LIGHT_RES texels:
// the 6 faces of a cube around the light (common/cube.glsl conventions), the
// one perspective face over a spot's cone with IZB_SPOT (faces.glsl), or,
// with IZB_ORTHO (a directional light), one orthographic grid fitted to the
// receivers (ortho.glsl). Light texel (column, row, face) has index
// (face * LIGHT_RES + row) * LIGHT_RES + column.
//
//   counters[CLUST]   node allocators: bank b owns nodes [b * BANK, (b + 1) * BANK)
//   head_data[...]    per light texel: 1 + index of its list's first node, 0 = empty list
//   nodes[]           one per covered eye pixel: link = 1 + next node (0 = end),
//                     vp_pos = eye pixel (x, y), lp_pos = light-screen position (texels, face-local)
//   light_depth[W*H]  per eye pixel: floatBitsToUint(distance light -> nearest occluder that
//                     counts; IZB_ORTHO: distance receiver -> nearest occluder), 0xFFFFFFFF = none
//                     (lit); positive floats order as their bits, so atomicMin on the uint keeps
//                     the nearest.
#if defined(IZB_ORTHO) || defined(IZB_SPOT)
#define IZB_FACES 1
#else
#define IZB_FACES 6
#endif

struct node { uint link; uvec2 vp_pos; vec2 lp_pos; };

#ifndef IZB_READONLY
layout(std430, binding = 2) buffer data {
    volatile uint counters[CLUST];
    coherent uint head_data[IZB_FACES * LIGHT_RES * LIGHT_RES];
    writeonly node nodes[];
};
#else
layout(std430, binding = 2) readonly buffer data {
    uint counters[CLUST];
    uint head_data[IZB_FACES * LIGHT_RES * LIGHT_RES];
    node nodes[];
};
#endif
layout(std430, binding = 3) buffer light_depth { coherent uint depth[]; };

const uint IZB_EMPTY = 0xFFFFFFFFu;
