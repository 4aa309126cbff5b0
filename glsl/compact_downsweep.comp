// compact_downsweep: stream compaction fused into the scan's last level: each tile of WG*ITEMS
// flags (0 or 1) is scanned as scan_downsweep does (its offset from the level above), and every
// set flag writes its index to indices[offset] straight away, so the offsets are never stored
// and read back; the invocation holding element n - 1 writes the count.
#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
#include "scan.glsl"

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint ITEMS = 16;
layout(std430, binding = 0) readonly buffer Flags { uvec4 flags[]; };
layout(std430, binding = 1) readonly buffer Offsets { uint offsets[]; };
layout(std430, binding = 2) writeonly buffer Indices { uint indices[]; };
layout(std430, binding = 3) writeonly buffer Count { uint count[]; };

void main() {
    uint g = group_index();
    uint tile = WG * ITEMS;
    if (g * tile >= max(params.n, 1u)) {
        return; // padding of the 2-D grid: the whole workgroup leaves
    }
    uint first = (g * tile + gl_LocalInvocationID.x * ITEMS) / 4u;
    uvec4 x[ITEMS / 4u];
    uint total = 0u;
    [[unroll]] for (uint k = 0u; k < ITEMS / 4u; ++k) {
        x[k] = flags[group_clamped(first + k)] * group_live(first + k);
        total += x[k].x + x[k].y + x[k].z + x[k].w;
    }
    uint running = offsets[g] + tile_exclusive_sum(total);
    [[unroll]] for (uint k = 0u; k < ITEMS / 4u; ++k) {
        [[unroll]] for (uint c = 0u; c < 4u; ++c) {
            // Within n always for 0/1 flags; other flags give garbage, never a write out of range.
            if (x[k][c] != 0u && running < params.n) {
                indices[running] = (first + k) * 4u + c;
            }
            running += x[k][c];
        }
    }
    uint last = max(params.n, 1u) - 1u;
    if (last >= first * 4u && last < first * 4u + ITEMS) {
        count[0] = running; // everything up to this invocation's end, which holds element n - 1
    }
}
