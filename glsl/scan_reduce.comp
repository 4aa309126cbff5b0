// scan_reduce: the sum of each workgroup's tile of WG input elements
// (the first level of reduce-then-scan). partials[g] = sum(input[g*WG .. g*WG+WG)).
#version 450
#extension GL_KHR_shader_subgroup_arithmetic : require
#extension GL_GOOGLE_include_directive : require
#include "scan.glsl"

layout(local_size_x_id = 0) in;
layout(std430, binding = 0) readonly buffer Input { uint values[]; };
layout(std430, binding = 1) writeonly buffer Partials { uint partials[]; };

shared uint subgroup_sums[WG];

void main() {
    uint g = group_index();
    if (g * WG >= params.n) {
        return; // padding of the 2-D grid: the whole workgroup leaves
    }
    uint i = g * WG + gl_LocalInvocationID.x;
    uint v = i < params.n ? values[i] : 0u;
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
