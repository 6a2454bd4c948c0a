//! Reading MCAP files record by record, tolerating a cut-off end, and rebuilding the
//! summary section of a cut-off file (for `rpp_record --reindex`).
//!
//! [`scan`] walks the data section from the start and stops at the first record that is
//! incomplete or does not check out (a chunk whose length, CRC or inner records are
//! wrong). [`repair_tail`] then gives the bytes that turn the file, cut after its last good
//! record, back into a complete MCAP: Message Indexes for a last chunk that lacks them, a
//! final `rosbag2` Metadata record, DataEnd, and a summary section (Schemas, Channels,
//! Statistics, Chunk Indexes, Metadata Indexes, Summary Offsets) with Footer and magic.
//! Only uncompressed chunks can be indexed (what rosbag2 and `rpp_record` write).

use std::collections::{BTreeMap, BTreeSet};

use anyhow::{bail, Result};

pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

pub mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const STATISTICS: u8 = 0x0B;
    pub const METADATA: u8 = 0x0C;
    pub const METADATA_INDEX: u8 = 0x0D;
    pub const SUMMARY_OFFSET: u8 = 0x0E;
    pub const DATA_END: u8 = 0x0F;
}

/// Length of the Footer record (opcode + length + 8 + 8 + 4).
const FOOTER_LEN: usize = 1 + 8 + 20;

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SchemaRec {
    pub id: u16,
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ChannelRec {
    pub id: u16,
    pub schema_id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
}

/// One message as found in a chunk.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MessageRef {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    /// Offset of the Message record inside the chunk's (uncompressed) records.
    pub offset_in_chunk: u64,
}

#[derive(Clone, Debug, Default)]
pub struct ChunkInfo {
    /// Offset of the Chunk record in the file.
    pub offset: u64,
    /// Length of the whole Chunk record (opcode and length included).
    pub length: u64,
    pub message_start_time: u64,
    pub message_end_time: u64,
    pub uncompressed_size: u64,
    pub compressed_size: u64,
    pub compression: String,
    pub messages: Vec<MessageRef>,
    /// Message Index records found after the chunk: channel → file offset.
    pub index_offsets: BTreeMap<u16, u64>,
    /// Bytes from the first to the end of the last of those Message Index records.
    pub index_length: u64,
}

impl ChunkInfo {
    pub fn channels(&self) -> BTreeSet<u16> {
        self.messages.iter().map(|m| m.channel_id).collect()
    }

    /// True when every channel with messages in the chunk has its Message Index.
    pub fn fully_indexed(&self) -> bool {
        self.channels().iter().all(|c| self.index_offsets.contains_key(c))
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MetadataRec {
    pub offset: u64,
    pub length: u64,
    pub name: String,
    pub metadata: BTreeMap<String, String>,
}

/// What a scan found.
#[derive(Clone, Debug, Default)]
pub struct ScannedFile {
    pub profile: String,
    pub library: String,
    pub schemas: BTreeMap<u16, SchemaRec>,
    pub channels: BTreeMap<u16, ChannelRec>,
    pub chunks: Vec<ChunkInfo>,
    pub metadata: Vec<MetadataRec>,
    /// Messages outside chunks (counted, not indexed).
    pub loose_messages: Vec<MessageRef>,
    /// A DataEnd record and a valid Footer and end magic were found.
    pub complete: bool,
    /// End of the last good record of the data section (where a repair cuts).
    pub good_end: u64,
    /// Why the scan stopped early, if it did.
    pub stopped_because: Option<String>,
}

impl ScannedFile {
    /// Every message, chunked or not, in file order.
    pub fn all_messages(&self) -> impl Iterator<Item = &MessageRef> {
        self.chunks
            .iter()
            .flat_map(|c| c.messages.iter())
            .chain(self.loose_messages.iter())
    }

    pub fn message_count(&self) -> u64 {
        self.all_messages().count() as u64
    }

    pub fn channel_counts(&self) -> BTreeMap<u16, u64> {
        let mut m = BTreeMap::new();
        for msg in self.all_messages() {
            *m.entry(msg.channel_id).or_insert(0) += 1;
        }
        m
    }

    /// `(first, last)` log time, if there are messages.
    pub fn time_range(&self) -> Option<(u64, u64)> {
        let mut it = self.all_messages().map(|m| m.log_time);
        let first = it.next()?;
        Some(it.fold((first, first), |(a, b), t| (a.min(t), b.max(t))))
    }
}

struct Cur<'a> {
    b: &'a [u8],
    p: usize,
}

impl<'a> Cur<'a> {
    fn new(b: &'a [u8]) -> Self {
        Self { b, p: 0 }
    }
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let end = self.p.checked_add(n)?;
        let s = self.b.get(self.p..end)?;
        self.p = end;
        Some(s)
    }
    fn u8(&mut self) -> Option<u8> {
        self.take(1).map(|s| s[0])
    }
    fn u16(&mut self) -> Option<u16> {
        self.take(2).map(|s| u16::from_le_bytes([s[0], s[1]]))
    }
    fn u32(&mut self) -> Option<u32> {
        self.take(4)
            .map(|s| u32::from_le_bytes(s.try_into().unwrap_or_default()))
    }
    fn u64(&mut self) -> Option<u64> {
        self.take(8)
            .map(|s| u64::from_le_bytes(s.try_into().unwrap_or_default()))
    }
    fn string(&mut self) -> Option<String> {
        let n = self.u32()? as usize;
        self.take(n).map(|s| String::from_utf8_lossy(s).into_owned())
    }
    fn bytes32(&mut self) -> Option<&'a [u8]> {
        let n = self.u32()? as usize;
        self.take(n)
    }
    fn string_map(&mut self) -> Option<BTreeMap<String, String>> {
        let n = self.u32()? as usize;
        let mut inner = Cur::new(self.take(n)?);
        let mut m = BTreeMap::new();
        while inner.p < inner.b.len() {
            let k = inner.string()?;
            let v = inner.string()?;
            m.insert(k, v);
        }
        Some(m)
    }
}

fn parse_schema(body: &[u8]) -> Option<SchemaRec> {
    let mut c = Cur::new(body);
    Some(SchemaRec {
        id: c.u16()?,
        name: c.string()?,
        encoding: c.string()?,
        data: c.bytes32()?.to_vec(),
    })
}

fn parse_channel(body: &[u8]) -> Option<ChannelRec> {
    let mut c = Cur::new(body);
    Some(ChannelRec {
        id: c.u16()?,
        schema_id: c.u16()?,
        topic: c.string()?,
        message_encoding: c.string()?,
        metadata: c.string_map()?,
    })
}

fn parse_message(body: &[u8], offset_in_chunk: u64) -> Option<MessageRef> {
    let mut c = Cur::new(body);
    Some(MessageRef {
        channel_id: c.u16()?,
        sequence: c.u32()?,
        log_time: c.u64()?,
        publish_time: c.u64()?,
        offset_in_chunk,
    })
}

/// One record: `(opcode, body, total length)`, or None if it does not fit in `b`.
fn record_at(b: &[u8], p: usize) -> Option<(u8, &[u8], usize)> {
    let mut c = Cur::new(b.get(p..)?);
    let opcode = c.u8()?;
    let len = usize::try_from(c.u64()?).ok()?;
    let body = c.take(len)?;
    Some((opcode, body, 9 + len))
}

struct ChunkBody<'a> {
    start: u64,
    end: u64,
    uncompressed_size: u64,
    crc: u32,
    compression: String,
    records: &'a [u8],
}

fn parse_chunk(body: &[u8]) -> Option<ChunkBody<'_>> {
    let mut c = Cur::new(body);
    let start = c.u64()?;
    let end = c.u64()?;
    let uncompressed_size = c.u64()?;
    let crc = c.u32()?;
    let compression = c.string()?;
    let n = usize::try_from(c.u64()?).ok()?;
    let records = c.take(n)?;
    Some(ChunkBody {
        start,
        end,
        uncompressed_size,
        crc,
        compression,
        records,
    })
}

/// Scan a whole MCAP file held in memory.
pub fn scan(b: &[u8]) -> Result<ScannedFile> {
    if b.len() < MAGIC.len() || &b[..8] != MAGIC {
        bail!("not an MCAP file (bad magic)");
    }
    let mut out = ScannedFile::default();
    let mut p = 8usize;
    match record_at(b, p) {
        Some((op::HEADER, body, n)) => {
            let mut c = Cur::new(body);
            out.profile = c.string().unwrap_or_default();
            out.library = c.string().unwrap_or_default();
            p += n;
        }
        _ => bail!("no complete Header record"),
    }
    out.good_end = p as u64;
    loop {
        let Some((opcode, body, n)) = record_at(b, p) else {
            out.stopped_because = Some(if p < b.len() {
                format!("incomplete record at offset {p}")
            } else {
                "end of file before DataEnd".into()
            });
            break;
        };
        if opcode == op::DATA_END {
            out.good_end = p as u64;
            out.complete = footer_ok(b);
            if !out.complete {
                out.stopped_because = Some("DataEnd found but no valid Footer".into());
            }
            return Ok(finish(out));
        }
        if let Err(why) = scan_record(&mut out, opcode, body, p, n) {
            out.stopped_because = Some(why);
            break;
        }
        p += n;
        out.good_end = p as u64;
    }
    Ok(finish(out))
}

/// One record of the data section (not DataEnd), at offset `p` and `n` bytes long, into
/// `out`; `Err(why)` when it is malformed (the scan stops before it). Summary records in
/// the data section would be odd: anything else is skipped.
fn scan_record(out: &mut ScannedFile, opcode: u8, body: &[u8], p: usize, n: usize) -> std::result::Result<(), String> {
    match opcode {
        op::SCHEMA => {
            let s = parse_schema(body).ok_or_else(|| format!("bad Schema record at {p}"))?;
            out.schemas.insert(s.id, s);
        }
        op::CHANNEL => {
            let ch = parse_channel(body).ok_or_else(|| format!("bad Channel record at {p}"))?;
            out.channels.insert(ch.id, ch);
        }
        op::MESSAGE => {
            let m = parse_message(body, 0).ok_or_else(|| format!("bad Message record at {p}"))?;
            out.loose_messages.push(m);
        }
        op::CHUNK => {
            let (info, schemas, channels) =
                scan_chunk(body, p as u64, n as u64).map_err(|e| format!("chunk at {p}: {e}"))?;
            out.schemas.extend(schemas.into_iter().map(|s| (s.id, s)));
            out.channels.extend(channels.into_iter().map(|c| (c.id, c)));
            out.chunks.push(info);
        }
        op::MESSAGE_INDEX => {
            let mut c = Cur::new(body);
            if let (Some(ch), Some(last)) = (c.u16(), out.chunks.last_mut()) {
                let chunk_end = last.offset + last.length;
                last.index_offsets.insert(ch, p as u64);
                last.index_length = (p + n) as u64 - chunk_end;
            }
        }
        op::METADATA => {
            let mut c = Cur::new(body);
            let (Some(name), Some(metadata)) = (c.string(), c.string_map()) else {
                return Err(format!("bad Metadata record at {p}"));
            };
            out.metadata.push(MetadataRec {
                offset: p as u64,
                length: n as u64,
                name,
                metadata,
            });
        }
        _ => {}
    }
    Ok(())
}

/// A cut-off file: drop a last chunk's partial Message Indexes (they are rebuilt).
fn finish(mut out: ScannedFile) -> ScannedFile {
    if out.complete {
        return out;
    }
    if let Some(last) = out.chunks.last_mut() {
        let chunk_end = last.offset + last.length;
        if !last.fully_indexed() && out.good_end <= chunk_end + last.index_length {
            last.index_offsets.clear();
            last.index_length = 0;
            out.good_end = chunk_end;
        }
    }
    out
}

fn footer_ok(b: &[u8]) -> bool {
    if b.len() < 8 + FOOTER_LEN + 8 || &b[b.len() - 8..] != MAGIC {
        return false;
    }
    let f = &b[b.len() - 8 - FOOTER_LEN..b.len() - 8];
    f[0] == op::FOOTER && u64::from_le_bytes(f[1..9].try_into().unwrap_or_default()) == 20
}

type ChunkScan = (ChunkInfo, Vec<SchemaRec>, Vec<ChannelRec>);

fn scan_chunk(body: &[u8], offset: u64, length: u64) -> Result<ChunkScan> {
    let Some(c) = parse_chunk(body) else {
        bail!("malformed chunk header");
    };
    if !c.compression.is_empty() {
        bail!("compressed chunk ({}) not supported", c.compression);
    }
    if c.records.len() as u64 != c.uncompressed_size {
        bail!(
            "records length {} differs from uncompressed_size {}",
            c.records.len(),
            c.uncompressed_size
        );
    }
    if c.crc != 0 && crc32fast::hash(c.records) != c.crc {
        bail!("CRC mismatch");
    }
    let mut info = ChunkInfo {
        offset,
        length,
        message_start_time: c.start,
        message_end_time: c.end,
        uncompressed_size: c.uncompressed_size,
        compressed_size: c.records.len() as u64,
        compression: c.compression.clone(),
        ..ChunkInfo::default()
    };
    let (mut schemas, mut channels) = (Vec::new(), Vec::new());
    let mut p = 0usize;
    while p < c.records.len() {
        let Some((opcode, rec, n)) = record_at(c.records, p) else {
            bail!("incomplete record inside chunk at {p}");
        };
        match opcode {
            op::SCHEMA => schemas.push(parse_schema(rec).ok_or_else(|| anyhow::anyhow!("bad Schema in chunk"))?),
            op::CHANNEL => channels.push(parse_channel(rec).ok_or_else(|| anyhow::anyhow!("bad Channel in chunk"))?),
            op::MESSAGE => info
                .messages
                .push(parse_message(rec, p as u64).ok_or_else(|| anyhow::anyhow!("bad Message in chunk"))?),
            _ => {}
        }
        p += n;
    }
    Ok((info, schemas, channels))
}

// ---------------------------------------------------------------------------------------
// Writing records

fn put_u16(v: &mut Vec<u8>, x: u16) {
    v.extend_from_slice(&x.to_le_bytes());
}
fn put_u32(v: &mut Vec<u8>, x: u32) {
    v.extend_from_slice(&x.to_le_bytes());
}
fn put_u64(v: &mut Vec<u8>, x: u64) {
    v.extend_from_slice(&x.to_le_bytes());
}
fn put_str(v: &mut Vec<u8>, s: &str) {
    put_u32(v, s.len() as u32);
    v.extend_from_slice(s.as_bytes());
}
fn put_map(v: &mut Vec<u8>, m: &BTreeMap<String, String>) {
    let mut inner = Vec::new();
    for (k, val) in m {
        put_str(&mut inner, k);
        put_str(&mut inner, val);
    }
    put_u32(v, inner.len() as u32);
    v.extend_from_slice(&inner);
}
fn record(out: &mut Vec<u8>, opcode: u8, body: &[u8]) {
    out.push(opcode);
    put_u64(out, body.len() as u64);
    out.extend_from_slice(body);
}

fn schema_body(s: &SchemaRec) -> Vec<u8> {
    let mut b = Vec::new();
    put_u16(&mut b, s.id);
    put_str(&mut b, &s.name);
    put_str(&mut b, &s.encoding);
    put_u32(&mut b, s.data.len() as u32);
    b.extend_from_slice(&s.data);
    b
}

fn channel_body(c: &ChannelRec) -> Vec<u8> {
    let mut b = Vec::new();
    put_u16(&mut b, c.id);
    put_u16(&mut b, c.schema_id);
    put_str(&mut b, &c.topic);
    put_str(&mut b, &c.message_encoding);
    put_map(&mut b, &c.metadata);
    b
}

/// Message Index records for `chunk` (one per channel, entries in log-time order), appended
/// to `out` (which starts at file offset `base`); the chunk's index offsets and length are
/// set to them.
fn index_chunk(chunk: &mut ChunkInfo, out: &mut Vec<u8>, base: u64) {
    let pos = |out: &Vec<u8>| base + out.len() as u64;
    let start = pos(out);
    let mut per_channel: BTreeMap<u16, Vec<(u64, u64)>> = BTreeMap::new();
    for m in &chunk.messages {
        per_channel
            .entry(m.channel_id)
            .or_default()
            .push((m.log_time, m.offset_in_chunk));
    }
    chunk.index_offsets.clear();
    for (ch, mut entries) in per_channel {
        entries.sort_by_key(|e| e.0);
        chunk.index_offsets.insert(ch, pos(out));
        let mut b = Vec::new();
        put_u16(&mut b, ch);
        put_u32(&mut b, (entries.len() * 16) as u32);
        for (t, o) in entries {
            put_u64(&mut b, t);
            put_u64(&mut b, o);
        }
        record(out, op::MESSAGE_INDEX, &b);
    }
    chunk.index_length = pos(out) - start;
}

/// The Statistics record's body: counts, the time range, messages per channel.
fn statistics_body(scan: &ScannedFile, metadata_count: usize, chunk_count: usize) -> Vec<u8> {
    let counts = scan.channel_counts();
    let (t0, t1) = scan.time_range().unwrap_or((0, 0));
    let mut st = Vec::new();
    put_u64(&mut st, scan.message_count());
    put_u16(&mut st, scan.schemas.len() as u16);
    put_u32(&mut st, scan.channels.len() as u32);
    put_u32(&mut st, 0); // attachments
    put_u32(&mut st, metadata_count as u32);
    put_u32(&mut st, chunk_count as u32);
    put_u64(&mut st, t0);
    put_u64(&mut st, t1);
    put_u32(&mut st, (counts.len() * 10) as u32);
    for (ch, n) in &counts {
        put_u16(&mut st, *ch);
        put_u64(&mut st, *n);
    }
    st
}

/// A Chunk Index record's body.
fn chunk_index_body(c: &ChunkInfo) -> Vec<u8> {
    let mut b = Vec::new();
    put_u64(&mut b, c.message_start_time);
    put_u64(&mut b, c.message_end_time);
    put_u64(&mut b, c.offset);
    put_u64(&mut b, c.length);
    put_u32(&mut b, (c.index_offsets.len() * 10) as u32);
    for (ch, o) in &c.index_offsets {
        put_u16(&mut b, *ch);
        put_u64(&mut b, *o);
    }
    put_u64(&mut b, c.index_length);
    put_str(&mut b, &c.compression);
    put_u64(&mut b, c.compressed_size);
    put_u64(&mut b, c.uncompressed_size);
    b
}

/// A Metadata Index record's body.
fn metadata_index_body(m: &MetadataRec) -> Vec<u8> {
    let mut b = Vec::new();
    put_u64(&mut b, m.offset);
    put_u64(&mut b, m.length);
    put_str(&mut b, &m.name);
    b
}

/// The bytes to append at [`ScannedFile::good_end`] to make the file a complete MCAP.
/// `final_metadata`: Metadata records to add before DataEnd (e.g. the `rosbag2` one).
pub fn repair_tail(scan: &ScannedFile, final_metadata: &[(String, BTreeMap<String, String>)]) -> Vec<u8> {
    let mut out = Vec::new();
    let base = scan.good_end;
    let pos = |out: &Vec<u8>| base + out.len() as u64;
    let mut chunks = scan.chunks.clone();
    // Message Indexes for a last chunk that lacks them
    if let Some(last) = chunks.last_mut() {
        if !last.fully_indexed() {
            index_chunk(last, &mut out, base);
        }
    }
    let mut metadata = scan.metadata.clone();
    for (name, m) in final_metadata {
        let offset = pos(&out);
        let mut b = Vec::new();
        put_str(&mut b, name);
        put_map(&mut b, m);
        record(&mut out, op::METADATA, &b);
        metadata.push(MetadataRec {
            offset,
            length: pos(&out) - offset,
            name: name.clone(),
            metadata: m.clone(),
        });
    }
    // DataEnd (data section CRC not computed)
    record(&mut out, op::DATA_END, &0u32.to_le_bytes());

    let summary_start = pos(&out);
    let summary_from = out.len();
    let mut offsets: Vec<(u8, u64, u64)> = Vec::new();
    let mut group = |out: &mut Vec<u8>, opcode: u8, bodies: Vec<Vec<u8>>| {
        if bodies.is_empty() {
            return;
        }
        let start = base + out.len() as u64;
        for b in bodies {
            record(out, opcode, &b);
        }
        offsets.push((opcode, start, base + out.len() as u64 - start));
    };
    group(&mut out, op::SCHEMA, scan.schemas.values().map(schema_body).collect());
    group(
        &mut out,
        op::CHANNEL,
        scan.channels.values().map(channel_body).collect(),
    );
    group(
        &mut out,
        op::STATISTICS,
        vec![statistics_body(scan, metadata.len(), chunks.len())],
    );
    group(&mut out, op::CHUNK_INDEX, chunks.iter().map(chunk_index_body).collect());
    group(
        &mut out,
        op::METADATA_INDEX,
        metadata.iter().map(metadata_index_body).collect(),
    );
    let summary_offset_start = pos(&out);
    for (opcode, start, len) in offsets.clone() {
        let mut b = vec![opcode];
        put_u64(&mut b, start);
        put_u64(&mut b, len);
        record(&mut out, op::SUMMARY_OFFSET, &b);
    }
    // Footer; the CRC covers the summary section through summary_offset_start
    out.push(op::FOOTER);
    put_u64(&mut out, 20);
    put_u64(&mut out, summary_start);
    put_u64(&mut out, summary_offset_start);
    let crc = crc32fast::hash(&out[summary_from..]);
    put_u32(&mut out, crc);
    out.extend_from_slice(MAGIC);
    out
}
