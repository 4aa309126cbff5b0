// segbox_reduce: the (flag, box) monoid product of each workgroup's tile of WG*ITEMS points
// (level 0: records of params.stride words, a multiple of 4, xyz first; above: 8-word boxes) to
// out_boxes[g] (8 words) and out_flags[g].
#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
#include "segbox.glsl"

layout(local_size_x_id = 0) in;
layout(std430, binding = 0) readonly buffer Points { vec4 points[]; };
layout(std430, binding = 1) readonly buffer Flags { uvec4 flags[]; };
layout(std430, binding = 2) writeonly buffer OutBoxes { vec4 out_boxes[]; };
layout(std430, binding = 3) writeonly buffer OutFlags { uint out_flags[]; };

void main() {
    uint g = group_index();
    uint tile = WG * ITEMS;
    if (g * tile >= params.n) {
        return; // padding of the 2-D grid: the whole workgroup leaves
    }
    // The monoid is not commutative: each invocation combines its own consecutive points in order.
    uint first = g * tile + gl_LocalInvocationID.x * ITEMS;
    uint last = params.n - 1u;
    uint words = params.stride != 0u ? params.stride : BOX_WORDS;
    FlagBox mine = box_identity();
    [[unroll]] for (uint k = 0u; k < ITEMS / 4u; ++k) {
        uint q = first / 4u + k;
        uvec4 f = flags[group_clamped(q)] * group_live(q);
        [[unroll]] for (uint c = 0u; c < 4u; ++c) {
            uint i = q * 4u + c;
            uint at = min(i, last) * (words / 4u);
            vec4 a = points[at];
            vec4 b = vec4(0.0);
            if (params.stride == 0u) {
                b = points[at + 1u];
            }
            mine = box_combine(mine, box_element(i, f[c], a, b));
        }
    }
    FlagBox total;
    segmented_box_tile_scan(mine, total);
    if (gl_LocalInvocationID.x == 0u) {
        out_boxes[2u * g] = vec4(total.lo, 0.0);
        out_boxes[2u * g + 1u] = vec4(total.hi, 0.0);
        out_flags[g] = total.flag;
    }
}
