//! The segmented box reduction kernels (`glsl/segbox_*.comp`) and their CPU
//! twins.
//!
//! Output modes of the segmented box downsweep.

use super::*;

/// Level 0: the box of every segment, at `out[segment]`.
pub const SEGMENTS: u32 = 0;
/// Levels above: the box of the product of all earlier elements.
pub const CARRY: u32 = 1;
/// Mode bit of both box kernels: the range is a later chunk of a
/// reduction longer than one binding, so its element 0 continues the
/// segment open at the previous chunk's end.
pub const CONTINUED: u32 = 2;

/// Element `i`'s head flag in a range launched with `mode`.
pub fn head(flag: u32, i: usize, mode: u32) -> u32 {
    u32::from(flag != 0 || (i == 0 && mode & CONTINUED == 0))
}

/// An axis-aligned box as the GPU stores it: min xyz, max xyz.
pub type Box6 = [f32; 6];

/// The empty box, identity of the box monoid.
pub const EMPTY_BOX: Box6 = [
    f32::INFINITY,
    f32::INFINITY,
    f32::INFINITY,
    f32::NEG_INFINITY,
    f32::NEG_INFINITY,
    f32::NEG_INFINITY,
];

#[inline]
fn min_of(a: f32, b: f32) -> f32 {
    if b < a {
        b
    } else {
        a
    }
}

#[inline]
fn max_of(a: f32, b: f32) -> f32 {
    if b > a {
        b
    } else {
        a
    }
}

/// Union of boxes, with the GPU's comparison order (bit-exact twin).
#[inline]
pub fn box_union(a: &Box6, b: &Box6) -> Box6 {
    [
        min_of(a[0], b[0]),
        min_of(a[1], b[1]),
        min_of(a[2], b[2]),
        max_of(a[3], b[3]),
        max_of(a[4], b[4]),
        max_of(a[5], b[5]),
    ]
}

/// The (flag, box) monoid.
#[inline]
pub fn box_combine(a: (u32, Box6), b: (u32, Box6)) -> (u32, Box6) {
    (a.0 | b.0, if b.0 != 0 { b.1 } else { box_union(&a.1, &b.1) })
}

/// Words per box between the levels of the box reduction: `[lo.xyz, 0,
/// hi.xyz, 0]`, two 16-byte groups.
pub const BOX_WORDS: usize = 8;

/// Element `i` of a box-kernel input: a point of `stride` words (xyz first)
/// or, with `stride` 0, an 8-word box.
fn box_at(words: &[u32], i: usize, stride: usize) -> Box6 {
    let f = |k: usize| f32::from_bits(words[k]);
    if stride == 0 {
        let s = i * BOX_WORDS;
        [f(s), f(s + 1), f(s + 2), f(s + 4), f(s + 5), f(s + 6)]
    } else {
        let s = i * stride;
        [f(s), f(s + 1), f(s + 2), f(s), f(s + 1), f(s + 2)]
    }
}

/// Segment box `k` of the reduction's output (6 words each).
fn segment_box_at(words: &[u32], k: usize) -> Box6 {
    let f = |j: usize| f32::from_bits(words[k * 6 + j]);
    [f(0), f(1), f(2), f(3), f(4), f(5)]
}

fn store_segment_box(words: &mut [u32], at: usize, b: &Box6) {
    for k in 0..6 {
        words[at * 6 + k] = b[k].to_bits();
    }
}

fn store_box(words: &mut [u32], at: usize, b: &Box6) {
    let w = &mut words[at * BOX_WORDS..(at + 1) * BOX_WORDS];
    for k in 0..3 {
        w[k] = b[k].to_bits();
        w[4 + k] = b[3 + k].to_bits();
    }
    w[3] = 0;
    w[7] = 0;
}

/// `segbox_reduce.comp`: buffers `[points, flags, out_boxes, out_flags]`;
/// element 0 starts a segment unless the mode has [`segbox::CONTINUED`].
pub fn segbox_reduce(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    let mode = push[scan::INCLUSIVE];
    let stride = push[scan::STRIDE] as usize;
    let wg = wg as usize;
    let (inputs, outputs) = buffers.split_at_mut(2);
    let (points, flags) = (&inputs[0], &inputs[1]);
    let (boxes, out_flags) = outputs.split_at_mut(1);
    for g in 0..groups as usize {
        if g * wg >= n {
            continue;
        }
        let mut acc = (0u32, EMPTY_BOX);
        for i in g * wg..(g * wg + wg).min(n) {
            let head = segbox::head(flags[i], i, mode);
            acc = box_combine(acc, (head, box_at(points, i, stride)));
        }
        store_box(&mut boxes[0], g, &acc.1);
        out_flags[0][g] = acc.0;
    }
}

/// `segbox_downsweep.comp`: buffers `[points, flags, carries, segment_ids,
/// origin, output]`.
pub fn segbox_downsweep(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let (inputs, output) = buffers.split_at_mut(5);
    box_downsweep(wg, groups, push, inputs, &mut output[0]);
}

/// `segbox_downsweep_far.comp`: buffers `[points, flags, carries,
/// segment_ids, origin, target, output]`, where `target` holds the device
/// address of `output` (not read here) and its length in boxes (word 2).
pub fn segbox_downsweep_far(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let capacity = buffers[5][2] as usize;
    let (inputs, rest) = buffers.split_at_mut(5);
    let output = &mut rest[1];
    let len = output.len().min(capacity * 6);
    box_downsweep(wg, groups, push, inputs, &mut output[..len]);
}

/// The box downsweep on `[points, flags, carries, segment_ids, origin]`
/// into `output` (segment boxes never past its end).
fn box_downsweep(wg: u32, groups: u32, push: &[u32], inputs: &[Vec<u32>], output: &mut [u32]) {
    let n = push[scan::N] as usize;
    let mode = push[scan::INCLUSIVE];
    let stride = push[scan::STRIDE] as usize;
    let wg = wg as usize;
    let (points, flags, carries, ids) = (&inputs[0], &inputs[1], &inputs[2], &inputs[3]);
    let origin = u32::from(inputs[4][0] != 0);
    for g in 0..groups as usize {
        if g * wg >= n.max(1) {
            continue;
        }
        let carry = box_at(carries, g, 0);
        let with_carry = |l: &(u32, Box6)| if l.0 != 0 { l.1 } else { box_union(&carry, &l.1) };
        let mut local = (0u32, EMPTY_BOX);
        for i in g * wg..(g * wg + wg).min(n) {
            let before = with_carry(&local);
            let head = segbox::head(flags[i], i, mode);
            local = box_combine(local, (head, box_at(points, i, stride)));
            if mode & 1 == segbox::SEGMENTS {
                let segment = ids[i].wrapping_sub(origin) as usize;
                if (i + 1 == n || flags[i + 1] != 0) && segment < output.len() / 6 {
                    store_segment_box(output, segment, &with_carry(&local));
                }
            } else {
                store_box(output, i, &before);
            }
        }
    }
}

/// Launch of [`segbox_reduce`]: `n` points of `stride` words (0: boxes),
/// the mode word `mode` (0 or [`segbox::CONTINUED`]).
pub fn segbox_reduce_launch(n: u32, wg: u32, stride: u32, mode: u32) -> Launch {
    let groups = n.div_ceil(wg);
    let width = if stride == 0 { BOX_WORDS } else { stride as usize };
    Launch {
        buffer_words: vec![
            n as usize * width,
            n as usize,
            groups as usize * BOX_WORDS,
            groups as usize,
        ],
        push: vec![n, mode, 0, stride],
        groups,
        prepare: sanitize_box_inputs,
    }
}

/// Launch of [`segbox_downsweep`] in `mode` on `n` points of `stride` words.
pub fn segbox_downsweep_launch(n: u32, wg: u32, mode: u32, stride: u32) -> Launch {
    let groups = n.div_ceil(wg).max(1);
    let width = if stride == 0 { BOX_WORDS } else { stride as usize };
    Launch {
        buffer_words: vec![
            n as usize * width,
            n as usize,
            groups as usize * BOX_WORDS,
            n as usize,
            1,
            n.max(1) as usize * BOX_WORDS,
        ],
        push: vec![n, mode, 0, stride],
        groups,
        prepare: sanitize_box_inputs,
    }
}

/// Random words made valid box-kernel input: points and carries become
/// finite normal floats (GPUs may flush denormals and order NaNs freely),
/// flags 0/1, segment ids the inclusive scan of the flags.
fn sanitize_box_inputs(buffers: &mut [Vec<u32>], _tile: u32) {
    let to_float = |w: u32| {
        let v = (w % 2_000_001) as f32 / 1000.0 - 1000.0;
        v.to_bits()
    };
    for w in buffers[0].iter_mut() {
        *w = to_float(*w);
    }
    for f in buffers[1].iter_mut() {
        *f = u32::from(*f != 0);
    }
    for w in buffers[2].iter_mut() {
        *w = to_float(*w);
    }
    if buffers.len() == 6 {
        // Segment ids consistent with the flags and the origin: every
        // segment index lands in the output.
        buffers[3] = scan_sequential(&buffers[1], true);
        buffers[4][0] = buffers[1].first().copied().unwrap_or(0);
    }
}

/// `segbox_carry.comp`: buffers `[segment_ids, origin, boxes, carry]`: the
/// box of the segment open at the end of a chunk of `n` elements, the carry
/// into the next chunk.
pub fn segbox_carry(_wg: u32, _groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    if n == 0 {
        return;
    }
    let origin = u32::from(buffers[1][0] != 0);
    let segment = buffers[0][n - 1].wrapping_sub(origin) as usize;
    let b = segment_box_at(&buffers[2], segment);
    store_box(&mut buffers[3], 0, &b);
}

/// `segbox_carry_far.comp`: buffers `[segment_ids, origin, target, carry,
/// boxes]`, `target` holding the address of `boxes` and its length in boxes.
pub fn segbox_carry_far(_wg: u32, _groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    if n == 0 {
        return;
    }
    let origin = u32::from(buffers[1][0] != 0);
    let capacity = buffers[2][2].max(1) as usize;
    let segment = (buffers[0][n - 1].wrapping_sub(origin) as usize).min(capacity - 1);
    let b = segment_box_at(&buffers[4], segment);
    store_box(&mut buffers[3], 0, &b);
}

/// Launch of [`segbox_carry`] on a chunk of `n` elements.
pub fn segbox_carry_launch(n: u32) -> Launch {
    Launch {
        buffer_words: vec![n.max(1) as usize, 1, n.max(1) as usize * 6, BOX_WORDS],
        push: vec![n, 0, 0, 0],
        groups: 1,
        prepare: sanitize_carry_inputs,
    }
}

/// Random words made valid [`segbox_carry`] input: the last segment id
/// names a box of the buffer.
fn sanitize_carry_inputs(buffers: &mut [Vec<u32>], _tile: u32) {
    let boxes = (buffers[2].len() / 6).max(1) as u32;
    let origin = buffers[1][0] & 1;
    buffers[1][0] = origin;
    if let Some(last) = buffers[0].last_mut() {
        *last = origin + *last % boxes;
    }
}

/// The device-wide segmented box reduction on the CPU by the GPU's schedule:
/// the box of every segment of `n` points (`stride` words each, xyz first),
/// `chunk` points at a time as the Vulkan driver runs it past one binding
/// (`u32::MAX`: one chunk): each chunk's levels, its top level opening with
/// the carry that [`segbox_carry`] took from the chunk before.
pub fn segbox_device(points: &[u32], flags: &[u32], n: u32, stride: u32, wg: u32, chunk: u32) -> Vec<Box6> {
    let width = if stride == 0 { BOX_WORDS } else { stride as usize };
    let flags = &flags[..n as usize];
    let ids = scan_sequential(flags, true);
    let origin = vec![flags.first().copied().unwrap_or(0)];
    let segments = compact_sequential(flags).len() + usize::from(n > 0 && flags.first() == Some(&0));
    let mut out = vec![0u32; segments.max(1) * 6];
    let mut carry = vec![0u32; BOX_WORDS];
    store_box(&mut carry, 0, &EMPTY_BOX);
    let mut start = 0u32;
    loop {
        let len = chunk.max(1).min(n - start);
        let range = start as usize..(start + len) as usize;
        let continued = if start > 0 { segbox::CONTINUED } else { 0 };
        let levels = scan_levels(len, wg);
        let chunk_points = points[range.start * width..range.end * width].to_vec();
        let mut inputs: Vec<(Vec<u32>, Vec<u32>)> = vec![(chunk_points, flags[range.clone()].to_vec())];
        for j in 1..levels.len() {
            let count = levels[j] as usize;
            let (p, f) = std::mem::take(&mut inputs[j - 1]);
            let s = if j == 1 { stride } else { 0 };
            let mut bufs = vec![p, f, vec![0u32; count * BOX_WORDS], vec![0u32; count]];
            segbox_reduce(wg, levels[j], &[levels[j - 1], continued, 0, s], &mut bufs);
            let of = bufs.pop().unwrap_or_default();
            let ob = bufs.pop().unwrap_or_default();
            let f = bufs.pop().unwrap_or_default();
            let p = bufs.pop().unwrap_or_default();
            inputs[j - 1] = (p, f);
            inputs.push((ob, of));
        }
        let mut carries = carry.clone();
        for j in (0..levels.len()).rev() {
            let groups = levels[j].div_ceil(wg).max(1);
            let (p, f) = std::mem::take(&mut inputs[j]);
            let (mode, s, target) = if j == 0 {
                (segbox::SEGMENTS, stride, std::mem::take(&mut out))
            } else {
                (segbox::CARRY, 0, vec![0u32; levels[j] as usize * BOX_WORDS])
            };
            let id_buf = if j == 0 {
                ids[range.clone()].to_vec()
            } else {
                vec![0u32; levels[j] as usize]
            };
            let mut bufs = vec![p, f, std::mem::take(&mut carries), id_buf, origin.clone(), target];
            segbox_downsweep(wg, groups, &[levels[j], mode | continued, 0, s], &mut bufs);
            let result = bufs.pop().unwrap_or_default();
            if j == 0 {
                out = result;
            } else {
                carries = result;
            }
        }
        start += len;
        if start >= n {
            break;
        }
        let mut bufs = vec![
            ids[range].to_vec(),
            origin.clone(),
            std::mem::take(&mut out),
            carry,
        ];
        segbox_carry(1, 1, &[len, 0, 0, 0], &mut bufs);
        carry = bufs.pop().unwrap_or_default();
        out = bufs.pop().unwrap_or_default();
    }
    (0..segments).map(|k| segment_box_at(&out, k)).collect()
}

/// The sequential oracle: the box of every segment (element 0 always starts one).
pub fn segbox_sequential(points: &[u32], flags: &[u32], n: usize, stride: usize) -> Vec<Box6> {
    let mut out: Vec<Box6> = Vec::new();
    for i in 0..n {
        let p = box_at(points, i, stride);
        if i == 0 || flags[i] != 0 {
            out.push(p);
        } else if let Some(last) = out.last_mut() {
            *last = box_union(last, &p);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The twin schedule, in one chunk and in chunks that cut segments
    /// anywhere (mid-tile, at tile starts, one point), against the
    /// sequential loop, for open and explicit first heads.
    #[test]
    fn chunked_box_schedule_matches_the_sequential_loop() {
        let n = 5000u32;
        let points: Vec<u32> = (0..n * 4)
            .map(|i| ((i.wrapping_mul(2_654_435_761) >> 9) % 20_001) as f32 * 0.01 - 100.0)
            .map(f32::to_bits)
            .collect();
        let layouts: Vec<Vec<u32>> = vec![
            (0..n).map(|i| u32::from(i == 0)).collect(),
            vec![0; n as usize],
            vec![1; n as usize],
            (0..n).map(|i| u32::from(i > 0 && i % 777 == 0)).collect(),
            (0..n)
                .map(|i| u32::from(i.wrapping_mul(40_503) % 7 == 0))
                .collect(),
        ];
        for flags in &layouts {
            let oracle = segbox_sequential(&points, flags, n as usize, 4);
            for chunk in [u32::MAX, 4096, 1000, 64, 1] {
                for wg in [16u32, 64] {
                    let got = segbox_device(&points, flags, n, 4, wg, chunk);
                    assert!(got == oracle, "chunk {chunk} wg {wg}: boxes differ");
                }
            }
        }
    }
}
