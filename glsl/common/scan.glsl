// Shared layout of the scan kernels: the u32 addition monoid, the push
// constants of every scan stage, and the workgroup-size specialization
// constant (set once from Rust: simppm_vulkan::kernels::SCAN_WORKGROUP).
#ifndef SIMPPM_SCAN_GLSL
#define SIMPPM_SCAN_GLSL

layout(constant_id = 0) const uint WG = 256;

layout(push_constant) uniform ScanParams {
    uint n;          // elements in this level
    uint mode;       // kernel-specific flavour: inclusive flag, output mode
    uint groups_x;   // workgroups per row of the 2-D dispatch
    uint stride;     // kernel-specific: words per input point (box kernels)
} params;

uint group_index() {
    return gl_WorkGroupID.y * params.groups_x + gl_WorkGroupID.x;
}

#endif
