// The per-instance rows of an instanced draw (runtime/gpu_scene.py, GpuInstances): row
// u_first_instance + gl_InstanceID holds the instance's object-to-world matrix and its normal
// matrix (inverse transpose of the linear part, computed on the CPU in float64), column-major.
// Binding 5 = runtime/gpu_scene.py INSTANCE_BINDING (clear of the shadow passes' own buffers).
struct InstanceRow {
    mat4 model;
    mat4 normal;
};
layout(std430, binding = 5) readonly buffer Instances { InstanceRow u_instance_rows[]; };
uniform int u_first_instance;   // the draw's first row in the buffer

InstanceRow instance_row() { return u_instance_rows[u_first_instance + gl_InstanceID]; }
