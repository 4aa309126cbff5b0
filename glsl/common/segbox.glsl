// Shared code of the segmented box reduction: the (head flag, box) monoid,
//   (fa, A) . (fb, B) = (fa | fb, fb != 0 ? B : A u B),
// with the empty box (+inf, -inf) as identity, and a workgroup-wide
// inclusive scan of it in shared memory. min/max are written as explicit
// comparisons so that the CPU twin reproduces them bit for bit.
#ifndef SIMPPM_SEGBOX_GLSL
#define SIMPPM_SEGBOX_GLSL

#include "scan.glsl"

// Output modes of segbox_downsweep.
const uint BOX_SEGMENTS = 0u; // level 0: one box per segment, written at the segment's last element
const uint BOX_CARRY = 1u;    // levels above: the box part of the product of elements 0..i-1

shared uint box_flag[WG];
shared vec3 box_lo[WG];
shared vec3 box_hi[WG];

float min_of(float a, float b) { return b < a ? b : a; }
float max_of(float a, float b) { return b > a ? b : a; }
vec3 min3(vec3 a, vec3 b) { return vec3(min_of(a.x, b.x), min_of(a.y, b.y), min_of(a.z, b.z)); }
vec3 max3(vec3 a, vec3 b) { return vec3(max_of(a.x, b.x), max_of(a.y, b.y), max_of(a.z, b.z)); }

#define BOX_INF uintBitsToFloat(0x7f800000u)

void segmented_box_tile_scan(uint flag, vec3 lo, vec3 hi) {
    uint t = gl_LocalInvocationID.x;
    box_flag[t] = flag;
    box_lo[t] = lo;
    box_hi[t] = hi;
    barrier();
    for (uint offset = 1u; offset < WG; offset <<= 1u) {
        uint f = box_flag[t];
        vec3 l = box_lo[t];
        vec3 h = box_hi[t];
        uint pf = 0u;
        vec3 pl = vec3(BOX_INF);
        vec3 ph = vec3(-BOX_INF);
        bool has = t >= offset;
        if (has) {
            pf = box_flag[t - offset];
            pl = box_lo[t - offset];
            ph = box_hi[t - offset];
        }
        barrier();
        if (has && f == 0u) {
            // (pf, P) . (0, B) = (pf, P u B); with f != 0 the element keeps its own box.
            box_lo[t] = min3(pl, l);
            box_hi[t] = max3(ph, h);
        }
        if (has) {
            box_flag[t] = f | pf;
        }
        barrier();
    }
}

#endif
