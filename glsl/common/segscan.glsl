// Shared code of the segmented scan: the (head flag, value) monoid and a
// workgroup-wide inclusive scan of it in shared memory.
//
// Segments are described by head flags (1 where a segment starts), one u32
// per element: the breadth-first search produces its node ranges as flags
// naturally, and flags let the segmented scan be the plain scan of a monoid,
//   (fa, va) . (fb, vb) = (fa | fb, fb != 0 ? vb : va + vb),
// which is associative but not commutative.
#ifndef SIMPPM_SEGSCAN_GLSL
#define SIMPPM_SEGSCAN_GLSL

#include "scan.glsl"

// Output modes of segscan_downsweep.
const uint SEG_EXCLUSIVE = 0u; // sum of the segment's values before i
const uint SEG_INCLUSIVE = 1u; // sum of the segment's values up to and including i
const uint SEG_CARRY = 2u;     // value part of the monoid product of elements 0..i-1 (levels above 0)

shared uint seg_flag[WG];
shared uint seg_value[WG];

// Inclusive scan of (flag, value) over the workgroup (Hillis-Steele); on
// return seg_flag/seg_value hold the inclusive products of the tile.
void segmented_tile_scan(uint flag, uint value) {
    uint t = gl_LocalInvocationID.x;
    seg_flag[t] = flag;
    seg_value[t] = value;
    barrier();
    for (uint offset = 1u; offset < WG; offset <<= 1u) {
        uint f = seg_flag[t];
        uint v = seg_value[t];
        uint pf = 0u;
        uint pv = 0u;
        bool has = t >= offset;
        if (has) {
            pf = seg_flag[t - offset];
            pv = seg_value[t - offset];
        }
        barrier();
        if (has) {
            seg_value[t] = f != 0u ? v : pv + v;
            seg_flag[t] = f | pf;
        }
        barrier();
    }
}

#endif
