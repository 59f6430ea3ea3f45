#version 450 core
// Copies one mip level of a cube map from a buffer into the texture (moderngl writes
// level 0 of cube maps only). Buffer: (6, size, size, 4) float16 as packed half pairs,
// face-major in GL order +X -X +Y -Y +Z -Z, row 0 first (row = t, column = s), as
// runtime/ibl.py lays faces out. One invocation per texel; z = face.
layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;
layout(rgba16f, binding = 0) uniform writeonly imageCube u_target;
layout(std430, binding = 0) readonly buffer Texels { uint halves[]; };
uniform int u_size;

void main()
{
    ivec3 texel = ivec3(gl_GlobalInvocationID.xyz);
    if (texel.x >= u_size || texel.y >= u_size)
        return;
    int index = ((texel.z * u_size + texel.y) * u_size + texel.x) * 2;
    imageStore(u_target, texel, vec4(unpackHalf2x16(halves[index]), unpackHalf2x16(halves[index + 1])));
}
