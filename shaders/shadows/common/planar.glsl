// Lookups in the planar shadow maps (runtime/passes/shadows/planar.py): the layers of a 2D
// array texture, each with its own world -> clip matrix.
//   ORTHOGRAPHIC (a define): a directional light's cascades. Layer k covers the view depths
//     up to u_split_far[k]; in the last u_split_band[k] metres before that it is blended into
//     layer k + 1 (fitted to cover the band too). Stored value: light-view depth (metres along
//     the light, dot(p, u_depth_axis.xyz) + u_depth_axis.w); a texel is u_layer_texel[k] metres.
//   otherwise: a spot's one perspective map. Stored value: the distance to the light (metres);
//     a texel spans u_layer_texel[0] metres at 1 m from the light (at the map's centre).
// Map coordinates uv = 0.5 clip.xy / clip.w + 0.5 in [0, 1]^2; texel (floor(uv R)); a tap offset
// of o texels is uv + o / R in every layer. Lookups are nearest and clamped to the layer.
// MAX_LAYERS (a define): the size of the uniform arrays.
#include "common/light.glsl"

uniform sampler2DArray u_map;           // R32F (R, R, MAX_LAYERS): see above, +inf = no caster
uniform mat4 u_layer_clip[MAX_LAYERS];  // world -> clip of each layer
uniform float u_layer_texel[MAX_LAYERS];
uniform float u_resolution;             // R, texels per layer edge
uniform vec4 u_light;                   // homogeneous light (common/light.glsl)
#ifdef ORTHOGRAPHIC
uniform int u_layers;                   // cascades in use
uniform vec4 u_depth_axis;              // light-view depth = dot(p, xyz) + w
uniform vec4 u_view_axis;               // camera view depth = dot(p, xyz) + w, metres
uniform float u_split_far[MAX_LAYERS];  // view depth where cascade k ends (metres)
uniform float u_split_band[MAX_LAYERS]; // width of the blend band before that end (metres)
#endif

// The value the map stores for a point p (metres).
float planar_value(vec3 p)
{
#ifdef ORTHOGRAPHIC
    return dot(p, u_depth_axis.xyz) + u_depth_axis.w;
#else
    return distance(p, u_light.xyz);
#endif
}

// World size (metres) of one texel of layer k at a point of value d (planar_value).
float planar_texel(int k, float d)
{
#ifdef ORTHOGRAPHIC
    return u_layer_texel[k];
#else
    return u_layer_texel[k] * d;
#endif
}

vec2 planar_uv(int k, vec3 p)
{
    vec4 c = u_layer_clip[k] * vec4(p, 1.0);
    return 0.5 * c.xy / c.w + 0.5;
}

// Stored value at uv + o / R of layer k (o in texels).
float planar_stored(int k, vec2 uv, vec2 o)
{
    int n = int(u_resolution);
    ivec2 t = clamp(ivec2(floor(uv * u_resolution + o)), ivec2(0), ivec2(n - 1));
    return texelFetch(u_map, ivec3(t, k), 0).r;
}

// The layers a point p uses: k0 and, where it lies in k0's blend band, k1 = k0 + 1 with the
// weight w of k1 (0 .. 1, linear in view depth); else k1 = k0 and w = 0.
void planar_layers(vec3 p, out int k0, out int k1, out float w)
{
    k0 = 0;
    k1 = 0;
    w = 0.0;
#ifdef ORTHOGRAPHIC
    float z = dot(p, u_view_axis.xyz) + u_view_axis.w;
    int last = u_layers - 1;
    while (k0 < last && z > u_split_far[k0])
        ++k0;
    k1 = k0;
    if (k0 < last && u_split_band[k0] > 0.0) {
        float start = u_split_far[k0] - u_split_band[k0];
        if (z > start) {
            k1 = k0 + 1;
            w = clamp((z - start) / u_split_band[k0], 0.0, 1.0);
        }
    }
#endif
}
