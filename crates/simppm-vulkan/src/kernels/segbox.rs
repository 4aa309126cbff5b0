//! The segmented box reduction driver (`segbox_reduce`, `segbox_downsweep`, `segbox_carry` and
//! their `_far` forms).

use super::*;

/// Segmented box reduction: the box of every segment of points (head flags;
/// element 0 always starts a segment), e.g. BBox(Q) of every node's queries.
///
/// Points longer than one storage-buffer binding holds (4M 32-byte records
/// on lavapipe) are reduced chunk by chunk over binding ranges: each chunk's
/// element 0 continues the segment open at the previous chunk's end
/// ([`twins::segbox::CONTINUED`]), its top level opens with that segment's
/// box so far, which `segbox_carry` copies from the output between chunks.
/// An output larger than one binding (5.5M segments on lavapipe) is written
/// and read through its device address (`segbox_downsweep_far`,
/// `segbox_carry_far`): where a chunk's segments land in it depends on the
/// flags, so it cannot be cut into ranges when recording. Devices without
/// `bufferDeviceAddress` reduce one binding's worth of boxes at most.
#[derive(Debug)]
pub struct SegmentedBoxes {
    scan: Scan,
    reduce: Arc<Kernel>,
    downsweep: Arc<Kernel>,
    carry: Arc<Kernel>,
    downsweep_far: Arc<Kernel>,
    carry_far: Arc<Kernel>,
    chunk: u32,
    always_far: bool,
}

/// Where the level-0 downsweeps write the segment boxes: the output bound,
/// or the buffer holding its address.
struct BoxOutput<'a> {
    downsweep: Arc<Kernel>,
    carry: Arc<Kernel>,
    binding: Bound<'a>,
}

/// The points a box reduction reads: `n` records of `stride` words (a
/// positive multiple of 4), each starting with its position's xyz as f32.
#[derive(Clone, Debug)]
pub struct Points<'a> {
    /// The records.
    pub buffer: Bound<'a>,
    /// How many.
    pub n: u32,
    /// Words per record.
    pub stride: u32,
}

/// One chunk of a box reduction: its points, flags and segment ids and the
/// whole reduction's first flag, `n` points of `stride` words, and whether
/// it continues the segment open at the previous chunk's end
/// ([`box_continued`]).
struct BoxChunk<'a> {
    inputs: [Bound<'a>; 4],
    n: u32,
    stride: u32,
    continued: u32,
}

impl SegmentedBoxes {
    /// Builds the pipelines.
    pub fn new(ctx: &Context) -> Result<Self> {
        Self::with_chunk(ctx, u32::MAX / SEGBOX_TILE * SEGBOX_TILE)
    }

    /// As [`SegmentedBoxes::new`] with chunks of at most `chunk` points (a
    /// multiple of [`SEGBOX_TILE`]; fewer where a binding holds fewer): tests
    /// use small chunks to cover the chunked path.
    pub fn with_chunk(ctx: &Context, chunk: u32) -> Result<Self> {
        if chunk == 0 || !chunk.is_multiple_of(SEGBOX_TILE) {
            return Err(Error::InvalidArgument(format!(
                "box reduction chunk of {chunk} points is not a positive multiple of {SEGBOX_TILE}"
            )));
        }
        Ok(Self {
            scan: Scan::new(ctx)?,
            reduce: shared(ctx, "segbox_reduce")?,
            downsweep: shared(ctx, "segbox_downsweep")?,
            carry: shared(ctx, "segbox_carry")?,
            downsweep_far: shared(ctx, "segbox_downsweep_far")?,
            carry_far: shared(ctx, "segbox_carry_far")?,
            chunk,
            always_far: false,
        })
    }

    /// The same writing the output through its device address whatever its
    /// size (tests cover that path with small outputs); an error on a device
    /// without `bufferDeviceAddress`.
    pub fn through_address(mut self, ctx: &Context) -> Result<Self> {
        if !ctx.info().buffer_device_address {
            return Err(Error::InvalidArgument(format!(
                "{} has no bufferDeviceAddress for an output written through its address",
                ctx.info().name
            )));
        }
        self.always_far = true;
        Ok(self)
    }

    /// Boxes of the segments of the first `n` points of `points` (`stride`
    /// u32 words each, xyz first as f32) with head flags `flags` (0 or 1),
    /// and waits; `segments` is their number (one more than the heads after
    /// element 0). Returns a buffer of `segments` boxes, 6 floats each (min
    /// xyz, max xyz).
    pub fn run(
        &self,
        ctx: &Context,
        points: &Buffer,
        flags: &Buffer,
        n: u32,
        stride: u32,
        segments: u32,
    ) -> Result<Rc<Buffer>> {
        let mut rec = Recording::new();
        let points = Points {
            buffer: points.into(),
            n,
            stride,
        };
        let out = self.record(ctx, &mut rec, points, flags.into(), segments)?;
        rec.submit(ctx)?;
        Ok(out)
    }

    /// Records the box reduction of `points` (segment heads in `flags`) into
    /// `rec`: `segments` boxes.
    pub fn record<'a>(
        &self,
        ctx: &Context,
        rec: &mut Recording<'a>,
        points: Points<'a>,
        flags: Bound<'a>,
        segments: u32,
    ) -> Result<Rc<Buffer>> {
        let Points {
            buffer: points,
            n,
            stride,
        } = points;
        if stride < 4 || !stride.is_multiple_of(4) {
            return Err(Error::InvalidArgument(format!(
                "point stride of {stride} words: the box kernels read points as 16-byte groups, \
                 so records are a positive multiple of 4 words"
            )));
        }
        let range = u64::from(ctx.info().max_storage_buffer_range);
        let out_bytes = u64::from(segments.max(1)) * 24;
        let fitting =
            (range / (u64::from(stride) * 4) / u64::from(SEGBOX_TILE)).max(1) * u64::from(SEGBOX_TILE);
        let chunk = fitting.min(u64::from(self.chunk)) as u32;
        let ids = self.scan.record(ctx, rec, flags.clone(), n, true)?.scanned[0].clone();
        let ids: Bound<'a> = ids.into();
        let origin = flags.words(0, 1);
        let out = scratch(ctx, "segment boxes".into(), u64::from(segments.max(1)) * 6)?;
        let output = if out_bytes > range || self.always_far {
            let Some(address) = out.device_address() else {
                return Err(Error::TooLarge(format!(
                    "{segments} segment boxes ({} MiB) exceed the device's {} MiB per storage binding, \
                     and it has no bufferDeviceAddress",
                    out_bytes >> 20,
                    range >> 20
                )));
            };
            // No binding holds the output: the recording keeps it alive until done.
            rec.keep(out.clone());
            let target = [address as u32, (address >> 32) as u32, segments.max(1), 0];
            BoxOutput {
                downsweep: self.downsweep_far.clone(),
                carry: self.carry_far.clone(),
                binding: Rc::new(Buffer::from_slice(ctx, "segment boxes address", &target)?).into(),
            }
        } else {
            BoxOutput {
                downsweep: self.downsweep.clone(),
                carry: self.carry.clone(),
                binding: out.clone().into(),
            }
        };
        let e = twins::EMPTY_BOX.map(f32::to_bits);
        let empty = [e[0], e[1], e[2], 0, e[3], e[4], e[5], 0];
        let carry = Rc::new(Buffer::from_slice(ctx, "segbox chunk carry", &empty)?);
        let mut start = 0u32;
        loop {
            let len = chunk.min(n - start);
            let part = ChunkRange { start, len };
            let chunk_points = points.words(
                u64::from(start) * u64::from(stride),
                u64::from(len) * u64::from(stride),
            );
            let continued = box_continued(start > 0);
            let chunk_in = BoxChunk {
                inputs: [chunk_points, part.of(&flags), part.of(&ids), origin.clone()],
                n: len,
                stride,
                continued,
            };
            self.record_chunk(ctx, rec, chunk_in, carry.clone(), &output)?;
            start += len;
            if start >= n {
                break;
            }
            rec.dispatch(
                &output.carry,
                vec![
                    part.of(&ids),
                    origin.clone(),
                    output.binding.clone(),
                    carry.clone().into(),
                ],
                vec![len, 0, 0, 0],
                Some(twins::scan::GROUPS_X),
                1,
                max_groups(ctx),
            );
        }
        Ok(out)
    }

    /// One chunk of `n` points: `inputs` are its points, flags and segment
    /// ids and the whole reduction's first flag; its top level opens with
    /// `carry`, its level 0 writes segment boxes to `out`.
    fn record_chunk<'a>(
        &self,
        ctx: &Context,
        rec: &mut Recording<'a>,
        chunk: BoxChunk<'a>,
        carry: Rc<Buffer>,
        out: &BoxOutput<'a>,
    ) -> Result<()> {
        let BoxChunk {
            inputs: [points, flags, ids, origin],
            n,
            stride,
            continued,
        } = chunk;
        let sched = Schedule::new(ctx, n, SEGBOX_TILE);
        let levels = sched.counts.clone();
        let sums = (1..levels.len())
            .map(|j| {
                Ok((
                    scratch(
                        ctx,
                        format!("segbox level {j} boxes"),
                        u64::from(levels[j]) * BOX_WORDS,
                    )?,
                    scratch(ctx, format!("segbox level {j} flags"), u64::from(levels[j]))?,
                ))
            })
            .collect::<Result<Vec<_>>>()?;
        let carries = (1..levels.len())
            .map(|j| {
                scratch(
                    ctx,
                    format!("segbox level {j} carries"),
                    u64::from(levels[j]) * BOX_WORDS,
                )
            })
            .collect::<Result<Vec<_>>>()?;
        let level_inputs = |j: usize| -> (Bound<'a>, Bound<'a>) {
            if j == 0 {
                (points.clone(), flags.clone())
            } else {
                (sums[j - 1].0.clone().into(), sums[j - 1].1.clone().into())
            }
        };
        let top = levels.len() - 1;
        sched.record(
            rec,
            |j| {
                let (p, f) = level_inputs(j - 1);
                (
                    self.reduce.clone(),
                    vec![p, f, sums[j - 1].0.clone().into(), sums[j - 1].1.clone().into()],
                    vec![levels[j - 1], continued, 0, if j == 1 { stride } else { 0 }],
                )
            },
            |j| {
                let (p, f) = level_inputs(j);
                let level_carry = if j == top {
                    carry.clone()
                } else {
                    carries[j].clone()
                };
                let (kernel, mode, s, target) = if j == 0 {
                    (
                        out.downsweep.clone(),
                        twins::segbox::SEGMENTS,
                        stride,
                        out.binding.clone(),
                    )
                } else {
                    (
                        self.downsweep.clone(),
                        twins::segbox::CARRY,
                        0,
                        carries[j - 1].clone().into(),
                    )
                };
                (
                    kernel,
                    vec![p, f, level_carry.into(), ids.clone(), origin.clone(), target],
                    vec![levels[j], mode | continued, 0, s],
                )
            },
        );
        Ok(())
    }
}
