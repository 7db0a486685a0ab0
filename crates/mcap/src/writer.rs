//! Where the messages go: the [`Sink`] trait and its MCAP file implementation.
//!
//! [`McapSink`] writes the MCAP format (version 0, <https://mcap.dev/spec>) itself: each
//! message record is appended to the open chunk's buffer in memory (one copy, no call into
//! the compressor per record), and the chunk is compressed once, as one lz4 frame of
//! independent blocks without content checksum (the chunk record's CRC-32 of the
//! uncompressed records covers it), when it reaches [`CHUNK_BYTES`]. The buffers are kept
//! between chunks, so a message allocates nothing once the first chunk is full. The
//! general-purpose `mcap` writer called the lz4 frame compressor (its content checksum,
//! its input copy) for each of the six small writes of a record, which made `track --mcap`
//! about three times as slow as `track`; its reader checks the files written here in the
//! tests, as does the PyPI `mcap` reader in `python/tests/test_mcap.py`.

use std::io::Write;

use crate::channels::{Channel, MESSAGE_ENCODING, SCHEMA_ENCODING};
use crate::error::{McapError, Result};
use crate::lz4frame::compress_frame;
use crate::schema::schema_text;

/// A destination of encoded messages: an MCAP file ([`McapSink`]), the live view
/// (`LiveServer` of the live module), or anything a library user writes.
pub trait Sink {
    /// Writes one message of `channel` at `time_ns` (ns since the run's time origin: the
    /// measurements' own time, simulated time in simulations). `data` is the message's JSON.
    ///
    /// # Errors
    /// As the destination reports them.
    fn write(&mut self, channel: Channel, time_ns: u64, data: &[u8]) -> Result<()>;

    /// Writes one message of `channel` at `time_ns` whose JSON `encode` appends to the
    /// buffer it is given: by default to `buf` (cleared first), then [`Sink::write`];
    /// [`McapSink`] has it append straight to the open chunk (no copy).
    ///
    /// # Errors
    /// As [`Sink::write`].
    fn write_encoded(
        &mut self,
        channel: Channel,
        time_ns: u64,
        buf: &mut Vec<u8>,
        encode: &mut dyn FnMut(&mut Vec<u8>),
    ) -> Result<()> {
        buf.clear();
        encode(buf);
        self.write(channel, time_ns, buf)
    }
}

/// Chunk compression of an [`McapSink`] (the chunk record's `compression`): lz4, fast to
/// write and small enough (JSON compresses about 3-5x).
pub const COMPRESSION: &str = "lz4";

/// Chunk size, bytes (uncompressed): large enough to compress well, small enough that a
/// viewer seeks quickly.
pub const CHUNK_BYTES: u64 = 1 << 20;

const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Record opcodes of the MCAP specification.
mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const STATISTICS: u8 = 0x0B;
    pub const SUMMARY_OFFSET: u8 = 0x0E;
    pub const DATA_END: u8 = 0x0F;
}

/// A writer that is never asked to seek: [`McapSink`] writes strictly in order, so a pipe
/// or a buffered file works. Kept for the callers of [`McapSink::streaming`].
#[derive(Debug)]
pub struct NoSeek<W>(W);

impl<W: Write> NoSeek<W> {
    /// Wraps `w`.
    pub fn new(w: W) -> Self {
        Self(w)
    }

    /// The wrapped writer.
    pub fn into_inner(self) -> W {
        self.0
    }
}

impl<W: Write> Write for NoSeek<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()
    }
}

/// Little-endian encoders of the spec's field types into a buffer.
trait Put {
    fn u8(&mut self, v: u8);
    fn u16(&mut self, v: u16);
    fn u32(&mut self, v: u32);
    fn u64(&mut self, v: u64);
    fn string(&mut self, s: &str);
    /// Opcode and a length that is patched by [`Put::end_record`]; returns the length's
    /// position.
    fn begin_record(&mut self, opcode: u8) -> usize;
    fn end_record(&mut self, at: usize);
}

impl Put for Vec<u8> {
    fn u8(&mut self, v: u8) {
        self.push(v);
    }
    fn u16(&mut self, v: u16) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32);
        self.extend_from_slice(s.as_bytes());
    }
    fn begin_record(&mut self, opcode: u8) -> usize {
        self.push(opcode);
        let at = self.len();
        self.u64(0);
        at
    }
    fn end_record(&mut self, at: usize) {
        let len = (self.len() - at - 8) as u64;
        self[at..at + 8].copy_from_slice(&len.to_le_bytes());
    }
}

/// One written chunk, for the summary's chunk index.
#[derive(Debug, Clone)]
struct ChunkIndex {
    start_ns: u64,
    end_ns: u64,
    offset: u64,
    length: u64,
    /// (channel id, file offset of its message index record).
    message_indexes: Vec<(u16, u64)>,
    message_index_length: u64,
    compressed: u64,
    uncompressed: u64,
}

/// A schema or channel record's fields, kept for the summary.
#[derive(Debug, Clone)]
struct Registered {
    schema_id: u16,
    channel_id: u16,
    channel: Channel,
}

/// An MCAP file being written: lz4 chunks, one schema per schema name and one channel per
/// [`Channel`] used (registered in the chunk of its first message), a message index per
/// channel after each chunk, and a summary section (schemas, channels, statistics, chunk
/// indexes, summary offsets). [`McapSink::finish`] completes the file; dropped unfinished,
/// the file lacks its last chunk and its summary (the caller writes to a temporary file
/// and renames it when complete).
pub struct McapSink<W: Write> {
    out: W,
    /// Bytes written to `out`.
    offset: u64,
    /// The open chunk's records, uncompressed.
    chunk: Vec<u8>,
    /// The open chunk's time span, ns.
    chunk_span: Option<(u64, u64)>,
    /// Per channel (by [`Channel::index`]): (log time ns, offset in `chunk`) of the open
    /// chunk's messages.
    index: [Vec<(u64, u64)>; Channel::ALL.len()],
    /// The compressed chunk (reused).
    compressed: Vec<u8>,
    /// A record being encoded outside the chunk (reused).
    scratch: Vec<u8>,
    ids: [Option<u16>; Channel::ALL.len()],
    schemas: Vec<&'static str>,
    registered: Vec<Registered>,
    chunks: Vec<ChunkIndex>,
    span: Option<(u64, u64)>,
    sequence: u32,
    counts: [u64; Channel::ALL.len()],
}

impl<W: Write> McapSink<W> {
    /// A log written to `w`, strictly in order (it never seeks).
    ///
    /// # Errors
    /// Writing the magic and the header fails.
    pub fn new(w: W) -> Result<Self> {
        let mut sink = Self {
            out: w,
            offset: 0,
            chunk: Vec::with_capacity(1 << 16),
            chunk_span: None,
            index: std::array::from_fn(|_| Vec::new()),
            compressed: Vec::new(),
            scratch: Vec::with_capacity(4096),
            ids: [None; Channel::ALL.len()],
            schemas: Vec::new(),
            registered: Vec::new(),
            chunks: Vec::new(),
            span: None,
            sequence: 0,
            counts: [0; Channel::ALL.len()],
        };
        let mut b = std::mem::take(&mut sink.scratch);
        b.clear();
        b.extend_from_slice(MAGIC);
        let at = b.begin_record(op::HEADER);
        b.string("");
        b.string(concat!("ultrapose-mcap ", env!("CARGO_PKG_VERSION")));
        b.end_record(at);
        sink.emit(&b)?;
        sink.scratch = b;
        Ok(sink)
    }

    /// Messages written per channel, in [`Channel::ALL`] order.
    pub fn counts(&self) -> &[u64; Channel::ALL.len()] {
        &self.counts
    }

    fn emit(&mut self, bytes: &[u8]) -> Result<()> {
        self.out.write_all(bytes)?;
        self.offset += bytes.len() as u64;
        Ok(())
    }

    fn schema_record(b: &mut Vec<u8>, id: u16, name: &str) -> Result<()> {
        let text = schema_text(name).ok_or_else(|| McapError::Mcap(format!("no schema {name}")))?;
        let at = b.begin_record(op::SCHEMA);
        b.u16(id);
        b.string(name);
        b.string(SCHEMA_ENCODING);
        b.string(&text);
        b.end_record(at);
        Ok(())
    }

    fn channel_record(b: &mut Vec<u8>, r: &Registered) {
        let at = b.begin_record(op::CHANNEL);
        b.u16(r.channel_id);
        b.u16(r.schema_id);
        b.string(r.channel.topic());
        b.string(MESSAGE_ENCODING);
        b.u32(0); // metadata: an empty map
        b.end_record(at);
    }

    /// The channel's id, registering its schema and channel in the open chunk first.
    fn channel_id(&mut self, channel: Channel) -> Result<u16> {
        if let Some(id) = self.ids[channel.index()] {
            return Ok(id);
        }
        let name = channel.schema_name();
        let schema_id = match self.schemas.iter().position(|s| *s == name) {
            Some(i) => i as u16 + 1,
            None => {
                self.schemas.push(name);
                let id = self.schemas.len() as u16;
                Self::schema_record(&mut self.chunk, id, name)?;
                id
            }
        };
        let r = Registered {
            schema_id,
            channel_id: self.registered.len() as u16 + 1,
            channel,
        };
        Self::channel_record(&mut self.chunk, &r);
        self.ids[channel.index()] = Some(r.channel_id);
        let id = r.channel_id;
        self.registered.push(r);
        Ok(id)
    }

    /// Compresses and writes the open chunk and its message indexes.
    fn finish_chunk(&mut self) -> Result<()> {
        let Some((start_ns, end_ns)) = self.chunk_span.take() else {
            return Ok(());
        };
        let uncompressed_crc = crc32fast::hash(&self.chunk);
        let mut compressed = std::mem::take(&mut self.compressed);
        compress_frame(&self.chunk, &mut compressed)?;
        let mut b = std::mem::take(&mut self.scratch);
        b.clear();
        let at = b.begin_record(op::CHUNK);
        b.u64(start_ns);
        b.u64(end_ns);
        b.u64(self.chunk.len() as u64);
        b.u32(uncompressed_crc);
        b.string(COMPRESSION);
        b.u64(compressed.len() as u64);
        // The record's length counts the compressed records that follow.
        let len = (b.len() - at - 8 + compressed.len()) as u64;
        b[at..at + 8].copy_from_slice(&len.to_le_bytes());
        let chunk_offset = self.offset;
        self.emit(&b)?;
        self.emit(&compressed)?;
        let chunk_length = self.offset - chunk_offset;
        // Message indexes, in channel id order.
        let mut message_indexes = Vec::new();
        b.clear();
        let index_start = self.offset;
        for r in &self.registered {
            let entries = &self.index[r.channel.index()];
            if entries.is_empty() {
                continue;
            }
            message_indexes.push((r.channel_id, index_start + b.len() as u64));
            let at = b.begin_record(op::MESSAGE_INDEX);
            b.u16(r.channel_id);
            b.u32((entries.len() * 16) as u32);
            for &(t, o) in entries {
                b.u64(t);
                b.u64(o);
            }
            b.end_record(at);
        }
        self.emit(&b)?;
        self.chunks.push(ChunkIndex {
            start_ns,
            end_ns,
            offset: chunk_offset,
            length: chunk_length,
            message_indexes,
            message_index_length: b.len() as u64,
            compressed: compressed.len() as u64,
            uncompressed: self.chunk.len() as u64,
        });
        self.scratch = b;
        self.compressed = compressed;
        self.chunk.clear();
        for i in &mut self.index {
            i.clear();
        }
        Ok(())
    }

    /// Writes the last chunk, the summary section and the footer, and returns the
    /// destination.
    ///
    /// # Errors
    /// Writing fails.
    pub fn finish(mut self) -> Result<W> {
        self.finish_chunk()?;
        let mut b = std::mem::take(&mut self.scratch);
        b.clear();
        let at = b.begin_record(op::DATA_END);
        b.u32(0); // data section CRC: not computed
        b.end_record(at);
        self.emit(&b)?;
        // The summary: schemas, channels, statistics, chunk indexes (one group each).
        let summary_start = self.offset;
        b.clear();
        let mut groups = Vec::new();
        let group_start = b.len();
        for (i, name) in self.schemas.iter().enumerate() {
            Self::schema_record(&mut b, i as u16 + 1, name)?;
        }
        groups.push((op::SCHEMA, group_start, b.len()));
        let group_start = b.len();
        for r in &self.registered {
            Self::channel_record(&mut b, r);
        }
        groups.push((op::CHANNEL, group_start, b.len()));
        let group_start = b.len();
        let at = b.begin_record(op::STATISTICS);
        b.u64(self.counts.iter().sum());
        b.u16(self.schemas.len() as u16);
        b.u32(self.registered.len() as u32);
        b.u32(0); // attachments
        b.u32(0); // metadata
        b.u32(self.chunks.len() as u32);
        let (start, end) = self.span.unwrap_or((0, 0));
        b.u64(start);
        b.u64(end);
        b.u32((self.registered.len() * 10) as u32);
        for r in &self.registered {
            b.u16(r.channel_id);
            b.u64(self.counts[r.channel.index()]);
        }
        b.end_record(at);
        groups.push((op::STATISTICS, group_start, b.len()));
        let group_start = b.len();
        for c in &self.chunks {
            let at = b.begin_record(op::CHUNK_INDEX);
            b.u64(c.start_ns);
            b.u64(c.end_ns);
            b.u64(c.offset);
            b.u64(c.length);
            b.u32((c.message_indexes.len() * 10) as u32);
            for &(id, o) in &c.message_indexes {
                b.u16(id);
                b.u64(o);
            }
            b.u64(c.message_index_length);
            b.string(COMPRESSION);
            b.u64(c.compressed);
            b.u64(c.uncompressed);
            b.end_record(at);
        }
        groups.push((op::CHUNK_INDEX, group_start, b.len()));
        let summary_offset_start = summary_start + b.len() as u64;
        for (opcode, from, to) in groups.into_iter().filter(|g| g.2 > g.1) {
            let at = b.begin_record(op::SUMMARY_OFFSET);
            b.u8(opcode);
            b.u64(summary_start + from as u64);
            b.u64((to - from) as u64);
            b.end_record(at);
        }
        // The footer; its CRC covers the summary up to and including summary_offset_start.
        let footer = b.len();
        b.u8(op::FOOTER);
        b.u64(20);
        b.u64(summary_start);
        b.u64(summary_offset_start);
        let crc = crc32fast::hash(&b);
        b.u32(crc);
        debug_assert_eq!(b.len() - footer, 29);
        b.extend_from_slice(MAGIC);
        self.emit(&b)?;
        self.out.flush()?;
        Ok(self.out)
    }
}

impl<W: Write> McapSink<NoSeek<W>> {
    /// A log written to `w` through [`NoSeek`] (a pipe, or a file written through a
    /// buffer); the same as [`McapSink::new`], which never seeks either.
    ///
    /// # Errors
    /// Writing the header fails.
    pub fn streaming(w: W) -> Result<Self> {
        Self::new(NoSeek::new(w))
    }
}

impl<W: Write> McapSink<W> {
    /// Appends a message record of `channel` at `time_ns` to the open chunk, its data
    /// appended by `data` (the record's length is patched after).
    fn message(
        &mut self,
        channel: Channel,
        time_ns: u64,
        data: &mut dyn FnMut(&mut Vec<u8>),
    ) -> Result<()> {
        if self.chunk.len() as u64 >= CHUNK_BYTES {
            self.finish_chunk()?;
        }
        let channel_id = self.channel_id(channel)?;
        self.sequence = self.sequence.wrapping_add(1);
        let b = &mut self.chunk;
        let offset = b.len() as u64;
        let at = b.begin_record(op::MESSAGE);
        b.u16(channel_id);
        b.u32(self.sequence);
        b.u64(time_ns);
        b.u64(time_ns);
        data(b);
        b.end_record(at);
        self.index[channel.index()].push((time_ns, offset));
        let widen = |s: Option<(u64, u64)>| match s {
            Some((a, z)) => Some((a.min(time_ns), z.max(time_ns))),
            None => Some((time_ns, time_ns)),
        };
        self.chunk_span = widen(self.chunk_span);
        self.span = widen(self.span);
        self.counts[channel.index()] += 1;
        Ok(())
    }
}

impl<W: Write> Sink for McapSink<W> {
    fn write(&mut self, channel: Channel, time_ns: u64, data: &[u8]) -> Result<()> {
        self.message(channel, time_ns, &mut |b| b.extend_from_slice(data))
    }

    fn write_encoded(
        &mut self,
        channel: Channel,
        time_ns: u64,
        _buf: &mut Vec<u8>,
        encode: &mut dyn FnMut(&mut Vec<u8>),
    ) -> Result<()> {
        self.message(channel, time_ns, encode)
    }
}

impl<S: Sink + ?Sized> Sink for &mut S {
    fn write(&mut self, channel: Channel, time_ns: u64, data: &[u8]) -> Result<()> {
        (**self).write(channel, time_ns, data)
    }

    fn write_encoded(
        &mut self,
        channel: Channel,
        time_ns: u64,
        buf: &mut Vec<u8>,
        encode: &mut dyn FnMut(&mut Vec<u8>),
    ) -> Result<()> {
        (**self).write_encoded(channel, time_ns, buf, encode)
    }
}

impl<S: Sink + ?Sized> Sink for Box<S> {
    fn write(&mut self, channel: Channel, time_ns: u64, data: &[u8]) -> Result<()> {
        (**self).write(channel, time_ns, data)
    }

    fn write_encoded(
        &mut self,
        channel: Channel,
        time_ns: u64,
        buf: &mut Vec<u8>,
        encode: &mut dyn FnMut(&mut Vec<u8>),
    ) -> Result<()> {
        (**self).write_encoded(channel, time_ns, buf, encode)
    }
}

/// Both sinks (a file and the live view).
impl<A: Sink, B: Sink> Sink for (A, B) {
    fn write(&mut self, channel: Channel, time_ns: u64, data: &[u8]) -> Result<()> {
        self.0.write(channel, time_ns, data)?;
        self.1.write(channel, time_ns, data)
    }
}

/// A sink that keeps nothing (the benchmark's baseline, a run without a log).
impl Sink for () {
    fn write(&mut self, _: Channel, _: u64, _: &[u8]) -> Result<()> {
        Ok(())
    }
}
