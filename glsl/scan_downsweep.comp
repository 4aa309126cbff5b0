// scan_downsweep: the scan of each workgroup's tile of WG*ITEMS elements plus the
// tile's offset (the exclusive scan of the tile sums from the level above):
// output[i] = offsets[g] + sum(values[g*TILE .. i]) (inclusive) or .. i-1 (exclusive).
#version 450
#extension GL_KHR_shader_subgroup_arithmetic : require
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
#include "scan.glsl"

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint ITEMS = 16;
layout(std430, binding = 0) readonly buffer Input { uvec4 values[]; };
layout(std430, binding = 1) readonly buffer Offsets { uint offsets[]; };
layout(std430, binding = 2) writeonly buffer Output { uvec4 result[]; };

void main() {
    uint g = group_index();
    uint tile = WG * ITEMS;
    if (g * tile >= max(params.n, 1u)) {
        return; // padding of the 2-D grid: the whole workgroup leaves
    }
    // Each invocation owns ITEMS consecutive elements (ITEMS / 4 groups, loaded once):
    // a sequential scan in registers, then a workgroup scan of the invocations' totals.
    uint first = (g * tile + gl_LocalInvocationID.x * ITEMS) / 4u;
    uvec4 x[ITEMS / 4u];
    uint total = 0u;
    [[unroll]] for (uint k = 0u; k < ITEMS / 4u; ++k) {
        x[k] = values[group_clamped(first + k)] * group_live(first + k);
        total += x[k].x + x[k].y + x[k].z + x[k].w;
    }
    uint running = offsets[g] + tile_exclusive_sum(total);
    [[unroll]] for (uint k = 0u; k < ITEMS / 4u; ++k) {
        uint q = first + k;
        uvec4 before;
        [[unroll]] for (uint c = 0u; c < 4u; ++c) {
            before[c] = running;
            running += x[k][c];
        }
        if (q * 4u < params.n) {
            result[q] = params.mode != 0u ? before + x[k] : before;
        }
    }
}
