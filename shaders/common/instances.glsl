// The per-instance rows of an instanced draw (runtime/gpu_scene.py, GpuInstances): per-instance vertex
// attributes (divisor 1) read from the group's row buffer, from the draw command's base instance on,
// holding the instance's object-to-world matrix and its normal matrix (inverse transpose of the linear
// part, computed on the CPU in float64), column-major. Names = gpu_scene.py INSTANCE_ATTRIBUTES; a stage
// that reads only the model matrix lets the compiler drop the normal one (its bytes are then skipped).
in mat4 in_instance_model;
in mat4 in_instance_normal;

struct InstanceRow {
    mat4 model;
    mat4 normal;
};

InstanceRow instance_row() { return InstanceRow(in_instance_model, in_instance_normal); }
