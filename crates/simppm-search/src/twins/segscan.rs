//! The segmented scan kernels (`glsl/segscan_*.comp`) and their CPU twins.
//!
//! Output modes of the segmented downsweep (push word `INCLUSIVE`).

use super::*;

/// Sum of the segment's values before the element.
pub const EXCLUSIVE: u32 = 0;
/// Sum of the segment's values up to and including the element.
pub const INCLUSIVE: u32 = 1;
/// Value part of the monoid product of all earlier elements (the carry
/// into the next level down).
pub const CARRY: u32 = 2;

/// The segmented-scan monoid on (head flag, value): associative, not commutative.
#[inline]
pub fn segmented_combine(a: (u32, u32), b: (u32, u32)) -> (u32, u32) {
    (a.0 | b.0, if b.0 != 0 { b.1 } else { a.1.wrapping_add(b.1) })
}

/// `segscan_local.comp`: buffers `[values, flags, output, out_values,
/// out_flags, open]`: each tile scanned as if it started a segment, its
/// product, and how far the segment open at its start reaches into it.
pub fn segscan_local(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    let mode = push[scan::INCLUSIVE];
    let wg = wg as usize;
    let (inputs, outputs) = buffers.split_at_mut(2);
    let (values, flags) = (&inputs[0], &inputs[1]);
    let [output, out_values, out_flags, open] = outputs else {
        panic!("segscan_local binds six buffers");
    };
    for g in 0..groups as usize {
        if g * wg >= n {
            continue;
        }
        let tile = g * wg..(g * wg + wg).min(n);
        let mut local = (0u32, 0u32);
        let mut first_head = None;
        for i in tile.clone() {
            let before = local.1;
            let head = u32::from(flags[i] != 0);
            if head != 0 && first_head.is_none() {
                first_head = Some(i - tile.start);
            }
            local = segmented_combine(local, (head, values[i]));
            output[i] = match mode {
                segscan::INCLUSIVE => local.1,
                segscan::EXCLUSIVE => local.1.wrapping_sub(values[i]),
                _ => before,
            };
        }
        out_values[g] = local.1;
        out_flags[g] = local.0;
        let count = tile.len();
        let reach = first_head.map_or(count, |h| h + usize::from(mode == segscan::CARRY));
        open[g] = reach.min(count) as u32;
    }
}

/// `segscan_fixup.comp`: buffers `[carries, open, output]`: the carry into
/// each tile added to its first `open[g]` outputs.
pub fn segscan_fixup(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    let wg = wg as usize;
    let (inputs, output) = buffers.split_at_mut(2);
    let (carries, open) = (&inputs[0], &inputs[1]);
    let output = &mut output[0];
    for g in 0..groups as usize {
        if g * wg >= n {
            continue;
        }
        let reach = (g * wg + (open[g] as usize).min(wg)).min(n);
        for o in &mut output[g * wg..reach] {
            *o = o.wrapping_add(carries[g]);
        }
    }
}

/// Launch of one level of [`segscan_local`] in `mode`.
pub fn segscan_local_launch(n: u32, wg: u32, mode: u32) -> Launch {
    let groups = n.div_ceil(wg).max(1);
    let g = n.div_ceil(wg) as usize;
    Launch {
        buffer_words: vec![n as usize, n as usize, n as usize, g, g, g],
        push: vec![n, mode, 0, 0],
        groups,
        prepare: any_input,
    }
}

/// Launch of one level of [`segscan_fixup`].
pub fn segscan_fixup_launch(n: u32, wg: u32) -> Launch {
    let groups = n.div_ceil(wg);
    Launch {
        buffer_words: vec![groups as usize, groups as usize, n as usize],
        push: vec![n, 0, 0, 0],
        groups,
        prepare: any_input,
    }
}

/// The whole device-wide segmented scan on the CPU by the GPU's schedule
/// (the levels of [`scan_levels`]): every level scanned tile by tile on the
/// way up, then fixed up from the top down with the carries of the level
/// above (the top level with `carry`, the carry into a chunk). Returns the
/// output and every level's final (carry-mode above level 0) output.
pub fn segscan_device(values: &[u32], flags: &[u32], wg: u32, mode: u32) -> (Vec<u32>, Vec<Vec<u32>>) {
    segscan_device_from(values, flags, wg, mode, 0)
}

/// [`segscan_device`] continuing a segment open before element 0 with `carry`.
pub fn segscan_device_from(
    values: &[u32],
    flags: &[u32],
    wg: u32,
    mode: u32,
    carry: u32,
) -> (Vec<u32>, Vec<Vec<u32>>) {
    let n = values.len() as u32;
    let levels = scan_levels(n, wg);
    let mut vals: Vec<Vec<u32>> = vec![values.to_vec()];
    let mut flgs: Vec<Vec<u32>> = vec![flags.to_vec()];
    let mut outs: Vec<Vec<u32>> = Vec::new();
    let mut opens: Vec<Vec<u32>> = Vec::new();
    for j in 0..levels.len() {
        let len = levels[j] as usize;
        let tiles = len.div_ceil(wg as usize);
        let m = if j == 0 { mode } else { segscan::CARRY };
        let mut bufs = vec![
            std::mem::take(&mut vals[j]),
            std::mem::take(&mut flgs[j]),
            vec![0u32; len],
            vec![0u32; tiles],
            vec![0u32; tiles],
            vec![0u32; tiles],
        ];
        segscan_local(
            wg,
            levels[j].div_ceil(wg).max(1),
            &[levels[j], m, 0, 0],
            &mut bufs,
        );
        opens.push(bufs.pop().unwrap_or_default());
        let (tile_flags, tile_values) = (bufs.pop().unwrap_or_default(), bufs.pop().unwrap_or_default());
        outs.push(bufs.pop().unwrap_or_default());
        flgs[j] = bufs.pop().unwrap_or_default();
        vals[j] = bufs.pop().unwrap_or_default();
        if j + 1 < levels.len() {
            vals.push(tile_values);
            flgs.push(tile_flags);
        }
    }
    let top = levels.len() - 1;
    let mut carries = vec![carry];
    for j in (0..levels.len()).rev() {
        if j < top || carry != 0 {
            let mut bufs = vec![
                std::mem::take(&mut carries),
                std::mem::take(&mut opens[j]),
                std::mem::take(&mut outs[j]),
            ];
            segscan_fixup(wg, levels[j].div_ceil(wg), &[levels[j], 0, 0, 0], &mut bufs);
            outs[j] = bufs.pop().unwrap_or_default();
        }
        carries = outs[j].clone();
    }
    let out = std::mem::take(&mut outs[0]);
    (out, outs)
}

/// The sequential oracle of the segmented scan.
pub fn segscan_sequential(values: &[u32], flags: &[u32], inclusive: bool) -> Vec<u32> {
    scan::running_sums(values, flags.iter().map(|&f| f != 0), inclusive)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn device_segmented_scan_twin_matches_the_sequential_loop() {
        let mut s = 7u32;
        let mut rnd = move || {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            s >> 8
        };
        for n in [0u32, 1, 5, 255, 256, 257, 4097, 70_000] {
            for density in [0u32, 1, 50, 1000] {
                let values: Vec<u32> = (0..n).map(|_| rnd()).collect();
                let flags: Vec<u32> = (0..n)
                    .map(|_| u32::from(density > 0 && rnd() % density == 0))
                    .collect();
                for (mode, inclusive) in [(segscan::EXCLUSIVE, false), (segscan::INCLUSIVE, true)] {
                    let (out, _) = segscan_device(&values, &flags, 64, mode);
                    assert_eq!(
                        out,
                        segscan_sequential(&values, &flags, inclusive),
                        "n={n} density={density}"
                    );
                    // Continuing an open segment (a later chunk): as if an
                    // element of value `carry` started the segment before.
                    let carry = 0x9e37_79b9;
                    let (out, _) = segscan_device_from(&values, &flags, 64, mode, carry);
                    let with: Vec<u32> = std::iter::once(carry).chain(values.iter().copied()).collect();
                    let heads: Vec<u32> = std::iter::once(1).chain(flags.iter().copied()).collect();
                    let mut oracle = segscan_sequential(&with, &heads, inclusive);
                    oracle.remove(0);
                    assert_eq!(out, oracle, "n={n} density={density} from a carry");
                }
            }
        }
    }
}
