// scan_reduce: the sum of each workgroup's tile of WG*ITEMS input elements
// (the first level of reduce-then-scan). partials[g] = sum(input[g*TILE .. g*TILE+TILE)).
#version 450
#extension GL_KHR_shader_subgroup_arithmetic : require
#extension GL_GOOGLE_include_directive : require
#include "scan.glsl"

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint ITEMS = 16;
layout(std430, binding = 0) readonly buffer Input { uvec4 values[]; };
layout(std430, binding = 1) writeonly buffer Partials { uint partials[]; };

shared uint subgroup_sums[WG];

void main() {
    uint g = group_index();
    uint tile = WG * ITEMS;
    if (g * tile >= params.n) {
        return; // padding of the 2-D grid: the whole workgroup leaves
    }
    // Strided groups (consecutive invocations read consecutive 16 bytes); the
    // sum does not depend on the order.
    uint base = g * (tile / 4u) + gl_LocalInvocationID.x;
    uvec4 acc = uvec4(0u);
    for (uint k = 0u; k < ITEMS / 4u; ++k) {
        uint q = base + k * WG;
        acc += values[group_clamped(q)] * group_live(q);
    }
    uint v = acc.x + acc.y + acc.z + acc.w;
    uint s = subgroupAdd(v);
    if (subgroupElect()) {
        subgroup_sums[gl_SubgroupID] = s;
    }
    barrier();
    if (gl_LocalInvocationID.x == 0) {
        uint total = 0u;
        for (uint k = 0u; k < gl_NumSubgroups; ++k) {
            total += subgroup_sums[k];
        }
        partials[g] = total;
    }
}
