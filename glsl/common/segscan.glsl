// Shared code of the segmented scan: the (head flag, value) monoid and a
// workgroup-wide inclusive scan of it. Each invocation owns ITEMS
// consecutive elements (specialization constant 1), loaded once as uvec4
// groups and kept in registers: their product is formed sequentially, the
// workgroup scans the invocations' products, and a second sequential pass
// over the registers writes the outputs; a tile is WG * ITEMS.
//
// Segments are described by head flags (1 where a segment starts), one u32
// per element: the breadth-first search produces its node ranges as flags
// naturally, and flags let the segmented scan be the plain scan of a monoid,
//   (fa, va) . (fb, vb) = (fa | fb, fb != 0 ? vb : va + vb),
// which is associative but not commutative.
//
// Within a subgroup the segmented sum is a difference of plain prefix sums:
// with P the inclusive subgroup sum and h the last head at or before a lane
// (an inclusive subgroup max of head lanes), seg = P[lane] - (P[h] - v[h]),
// exact in wrapping u32 arithmetic. Subgroup products then combine across
// the workgroup through shared memory: two barriers a tile, at any subgroup
// size. The same two barriers give the tile's first head (a subgroup min,
// then a min over the subgroups), which tells the fix-up pass how far the
// segment open at the tile's start reaches into it.
#ifndef SIMPPM_SEGSCAN_GLSL
#define SIMPPM_SEGSCAN_GLSL

#extension GL_KHR_shader_subgroup_arithmetic : require
#extension GL_KHR_shader_subgroup_shuffle : require
#include "scan.glsl"

// Output modes of segscan_local and segscan_fixup.
const uint SEG_EXCLUSIVE = 0u; // sum of the segment's values before i
const uint SEG_INCLUSIVE = 1u; // sum of the segment's values up to and including i
const uint SEG_CARRY = 2u;     // value part of the monoid product of elements 0..i-1 (levels above 0)

// No head: the first-head index of a run of elements without one.
const uint SEG_NO_HEAD = 0xffffffffu;

// Per subgroup: its product, then (after the scan) the product of all subgroups before it; its
// first head (tile-local index).
shared uint sg_flag[WG];
shared uint sg_value[WG];
shared uint sg_first[WG];
shared uint tile_first_head;

// The tile's inclusive products, as seen by one invocation.
struct SegPrefix {
    uint flag;   // a head at or before this element in the tile
    uint value;  // value part of the product from the tile start (or last head) to here
};

// `first`: the tile-local index of this invocation's first head (SEG_NO_HEAD: none); `tile_first`
// receives the tile's first head.
SegPrefix segmented_tile_scan(uint flag, uint value, uint first, out uint tile_first) {
    uint lane = gl_SubgroupInvocationID;
    uint first_in_subgroup = subgroupMin(first);
    uint prefix = subgroupInclusiveAdd(value);
    // Last head lane at or before this lane, +1 (0: none in the subgroup so far).
    uint head = subgroupInclusiveMax(flag != 0u ? lane + 1u : 0u);
    uint before_head = subgroupShuffle(prefix - value, head == 0u ? 0u : head - 1u);
    SegPrefix local;
    local.flag = head != 0u ? 1u : 0u;
    local.value = head != 0u ? prefix - before_head : prefix;
    if (lane == gl_SubgroupSize - 1u) {
        sg_flag[gl_SubgroupID] = local.flag;
        sg_value[gl_SubgroupID] = local.value;
        sg_first[gl_SubgroupID] = first_in_subgroup;
    }
    barrier();
    if (gl_LocalInvocationID.x == 0u) {
        // Exclusive monoid scan of the subgroup products, in place; the first head.
        uint f = 0u;
        uint v = 0u;
        uint first_head = SEG_NO_HEAD;
        for (uint k = 0u; k < gl_NumSubgroups; ++k) {
            first_head = min(first_head, sg_first[k]);
            uint kf = sg_flag[k];
            uint kv = sg_value[k];
            sg_flag[k] = f;
            sg_value[k] = v;
            v = kf != 0u ? kv : v + kv;
            f |= kf;
        }
        tile_first_head = first_head;
    }
    barrier();
    tile_first = tile_first_head;
    if (local.flag == 0u) {
        local.value += sg_value[gl_SubgroupID];
    }
    local.flag |= sg_flag[gl_SubgroupID];
    return local;
}

// The value part of the product of everything before this invocation's
// element(s) in the tile, including the tile's carry: from the lane below,
// or for a subgroup's first lane from the products of the subgroups before
// it (shared memory, still valid after segmented_tile_scan). Call from
// uniform control flow (it shuffles).
uint segmented_before(SegPrefix p, uint carry) {
    uint inclusive = p.flag != 0u ? p.value : carry + p.value;
    uint lane = gl_SubgroupInvocationID;
    uint below = subgroupShuffle(inclusive, lane == 0u ? 0u : lane - 1u);
    uint sid = gl_SubgroupID;
    uint first_lane_prev = sg_flag[sid] != 0u ? sg_value[sid] : carry + sg_value[sid];
    if (gl_LocalInvocationID.x == 0u) {
        return carry;
    }
    return lane == 0u ? first_lane_prev : below;
}

// Group q of the (flag, value) elements from its loaded words (read at group_clamped(q)), the
// lanes at or past n the identity (0, 0).
struct SegGroup {
    bvec4 head;
    uvec4 value;
};

SegGroup segmented_group(uvec4 values_q, uvec4 flags_q, uint q) {
    uvec4 live = group_live(q);
    SegGroup e;
    e.value = values_q * live;
    e.head = notEqual(flags_q * live, uvec4(0u));
    return e;
}

#endif
