// Shared layout of the scan kernels: the u32 addition monoid, the push
// constants of every scan stage, and the workgroup-size specialization
// constant (set once from Rust: simppm_vulkan::kernels::SCAN_WORKGROUP).
#ifndef SIMPPM_SCAN_GLSL
#define SIMPPM_SCAN_GLSL

#extension GL_KHR_shader_subgroup_arithmetic : require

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

// Element arrays of u32 are read and written as uvec4 groups: one memory instruction moves four
// elements, which on lavapipe (a loop over the SIMD lanes per load or store instruction) is
// most of the speed, and on GPUs means 16-byte accesses. The host rounds every buffer and
// binding range up to whole 16-byte groups, so the group holding element n - 1 is always
// readable and writable; groups past it are not, so reads clamp the group index and clear the
// lanes at or past n, and writes skip groups that start at or past n.

// Group q clamped to the last group holding an element (group 0 when n is 0).
uint group_clamped(uint q) {
    return min(q, (max(params.n, 1u) - 1u) >> 2);
}

// 1 for the lanes of group q below n, 0 for the rest.
uvec4 group_live(uint q) {
    return uvec4(lessThan(uvec4(q * 4u) + uvec4(0u, 1u, 2u, 3u), uvec4(params.n)));
}

// Per subgroup: its total, then the sum of the subgroups before it.
shared uint tile_subgroup_sums[WG];

// The sum of the invocations' totals before this one in the workgroup (an exclusive workgroup
// scan: subgroup arithmetic, then one invocation over the subgroups). Call from uniform control
// flow (two barriers).
uint tile_exclusive_sum(uint total) {
    uint inclusive = subgroupInclusiveAdd(total);
    if (gl_SubgroupInvocationID == gl_SubgroupSize - 1u) {
        tile_subgroup_sums[gl_SubgroupID] = inclusive;
    }
    barrier();
    if (gl_LocalInvocationID.x == 0u) {
        uint running = 0u;
        for (uint k = 0u; k < gl_NumSubgroups; ++k) {
            uint s = tile_subgroup_sums[k];
            tile_subgroup_sums[k] = running;
            running += s;
        }
    }
    barrier();
    return tile_subgroup_sums[gl_SubgroupID] + inclusive - total;
}

#endif
