#version 450 core
// A still image's running mean over its frames (runtime/passes/ssr/still.py, StillAccumulator):
//   u_frames >= 0: mean = frame (u_frames 0), else mean + (frame - mean) / (u_frames + 1), u_frames being the
//                  frames already in the mean; written to the mean and back into the frame's texture, which the
//                  passes after the composite read;
//   u_frames < 0:  the mean back into the frame's texture (a converged frame, whose composite did not run and
//                  whose texture a later pass, the particles', added to).
layout(local_size_x = 8, local_size_y = 8) in;
layout(rgba32f, binding = 0) uniform image2D u_frame;
layout(rgba32f, binding = 1) uniform image2D u_mean;
uniform int u_frames;
uniform ivec2 u_size;

void main()
{
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(p, u_size)))
        return;
    vec4 mean;
    if (u_frames < 0) {
        mean = imageLoad(u_mean, p);
    } else {
        vec4 frame = imageLoad(u_frame, p);
        mean = u_frames == 0 ? frame : imageLoad(u_mean, p) + (frame - imageLoad(u_mean, p)) / float(u_frames + 1);
        imageStore(u_mean, p, mean);
    }
    imageStore(u_frame, p, mean);
}
