//! ROS 1 bags (format 2.0) through the `rosbag` crate: the index section's connections and
//! chunk infos say which chunks hold a topic and how many messages; each chunk is then read
//! (and decompressed, bz2 or lz4) on its own, one at a time, so memory stays one chunk deep
//! whatever the bag's length. The crate maps the file into memory.
//!
//! Before the crate sees the file, the bag header and each chunk's record header are checked
//! here: the crate slices the map at the header's `index_pos` and allocates a chunk's
//! declared `size`, so a truncated bag (whose index lies beyond its end) or a garbled size
//! would make it panic or allocate gigabytes. A panic inside the crate is still caught
//! ([`guard`]) and becomes an error naming the file.

use std::collections::HashMap;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use rosbag::{ChunkRecord, IndexRecord, MessageRecord, RosBag};

use super::{guard, BagError, Catalog, MessageStream, TopicEntry};

/// The largest decompressed chunk read, bytes: more is taken for a garbled header.
const MAX_CHUNK_BYTES: u64 = 1 << 30;
/// `#ROSBAG V2.0\n`.
const MAGIC_LEN: u64 = 13;

/// An open ROS 1 bag and its index.
pub struct Ros1Bag {
    path: PathBuf,
    bag: RosBag,
    file: File,
    index_pos: u64,
    /// Connection id → (topic, type).
    conns: HashMap<u32, (String, String)>,
    /// Chunks in file order.
    chunks: Vec<ChunkEntry>,
}

/// One chunk of the index: where it is and how many messages of each connection it holds.
#[derive(Clone, Debug)]
struct ChunkEntry {
    pos: u64,
    counts: Vec<(u32, u32)>,
    start_ns: u64,
    end_ns: u64,
}

impl Ros1Bag {
    /// Opens the bag and reads its index section.
    ///
    /// # Errors
    /// [`BagError`] for a file that is not a complete, indexed ROS 1 bag.
    pub fn open(path: &Path) -> Result<Ros1Bag, BagError> {
        let io = |source| BagError::Io { path: path.to_path_buf(), source };
        let mut file = File::open(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        let index_pos = bag_header_index_pos(&mut file, path, len)?;
        let bag = guard(path, "opening the bag", || RosBag::new(path))?.map_err(|e| BagError::Container {
            path: path.to_path_buf(),
            offset: None,
            reason: e.to_string(),
        })?;
        let mut conns = HashMap::new();
        let mut chunks = Vec::new();
        guard(path, "reading the index", || -> Result<(), BagError> {
            for rec in bag.index_records() {
                let rec = rec.map_err(|e| BagError::Container {
                    path: path.to_path_buf(),
                    offset: Some(index_pos),
                    reason: format!("index section: {e}"),
                })?;
                match rec {
                    IndexRecord::Connection(c) => {
                        conns.insert(c.id, (c.topic.to_string(), c.tp.to_string()));
                    }
                    IndexRecord::ChunkInfo(ci) => chunks.push(ChunkEntry {
                        pos: ci.chunk_pos,
                        counts: ci.entries().map(|e| (e.conn_id, e.count)).collect(),
                        start_ns: ci.start_time,
                        end_ns: ci.end_time,
                    }),
                    IndexRecord::IndexData(_) => {}
                }
            }
            Ok(())
        })??;
        chunks.sort_by_key(|c| c.pos);
        Ok(Ros1Bag { path: path.to_path_buf(), bag, file, index_pos, conns, chunks })
    }

    /// The bag's topics from its index: counts exact, time ranges those of the chunks that
    /// hold each topic (`exact_times` reads them message by message).
    pub fn catalog(&mut self, exact_times: bool) -> Result<Catalog, BagError> {
        let mut topics: Vec<TopicEntry> = Vec::new();
        let mut ids: Vec<u32> = self.conns.keys().copied().collect();
        ids.sort_unstable();
        for id in ids {
            let (topic, type_name) = &self.conns[&id];
            let entry = match topics.iter_mut().position(|t| &t.topic == topic) {
                Some(k) => &mut topics[k],
                None => {
                    topics.push(TopicEntry::new(topic, type_name, "ros1"));
                    topics.last_mut().ok_or_else(|| self.err(None, "empty topic list".into()))?
                }
            };
            entry.conns.push(id);
        }
        let times = if exact_times { Some(self.message_times()?) } else { None };
        for t in &mut topics {
            for c in &self.chunks {
                let n: u64 = c.counts.iter().filter(|(id, _)| t.conns.contains(id)).map(|(_, n)| u64::from(*n)).sum();
                if n > 0 {
                    t.count += n;
                    if times.is_none() {
                        t.widen(c.start_ns);
                        t.widen(c.end_ns);
                    }
                }
            }
            if let Some(times) = &times {
                for id in &t.conns.clone() {
                    if let Some(&(a, b)) = times.get(id) {
                        t.widen(a);
                        t.widen(b);
                    }
                }
            }
        }
        Ok(Catalog { topics })
    }

    /// Each connection's earliest and latest receive time, from the index data after each
    /// chunk. The crate decompresses every chunk it passes, so each chunk's header is checked
    /// first, as before streaming it.
    fn message_times(&mut self) -> Result<HashMap<u32, (u64, u64)>, BagError> {
        let positions: Vec<u64> = self.chunks.iter().map(|c| c.pos).collect();
        for pos in positions {
            self.check_chunk(pos)?;
        }
        let mut times: HashMap<u32, (u64, u64)> = HashMap::new();
        guard(&self.path, "reading the chunk section", || -> Result<(), BagError> {
            for rec in self.bag.chunk_records() {
                let rec = rec.map_err(|e| self.err(None, format!("chunk section: {e}")))?;
                if let ChunkRecord::IndexData(d) = rec {
                    for e in d.entries() {
                        let t = times.entry(d.conn_id).or_insert((e.time, e.time));
                        t.0 = t.0.min(e.time);
                        t.1 = t.1.max(e.time);
                    }
                }
            }
            Ok(())
        })??;
        Ok(times)
    }

    /// The messages of `conns`, chunk by chunk.
    pub fn stream(self, conns: Vec<u32>) -> Ros1Stream {
        let chunks: Vec<u64> = self
            .chunks
            .iter()
            .filter(|c| c.counts.iter().any(|(id, n)| *n > 0 && conns.contains(id)))
            .map(|c| c.pos)
            .collect();
        Ros1Stream { bag: self, conns, chunks, next: 0 }
    }

    fn err(&self, offset: Option<u64>, reason: String) -> BagError {
        BagError::Container { path: self.path.clone(), offset, reason }
    }

    /// Checks the chunk record at `pos` before the crate reads it: its lengths within the
    /// chunk section, its decompressed size bounded.
    fn check_chunk(&mut self, pos: u64) -> Result<(), BagError> {
        let path = self.path.clone();
        let truncated = |what: &str| BagError::Container {
            path: path.clone(),
            offset: Some(pos),
            reason: format!("chunk record: {what}"),
        };
        let io = |source| BagError::Io { path: path.clone(), source };
        self.file.seek(SeekFrom::Start(pos)).map_err(io)?;
        let header_len = u64::from(read_u32(&mut self.file).map_err(|_| truncated("cut short"))?);
        if header_len > 64 * 1024 || pos + 4 + header_len + 4 > self.index_pos {
            return Err(truncated("header length beyond the chunk section"));
        }
        let mut header = vec![0u8; header_len as usize];
        self.file.read_exact(&mut header).map_err(|_| truncated("cut short"))?;
        let data_len = u64::from(read_u32(&mut self.file).map_err(|_| truncated("cut short"))?);
        if pos + 8 + header_len + data_len > self.index_pos {
            return Err(truncated("data beyond the chunk section"));
        }
        let size = header_fields(&header)
            .find(|(name, _)| *name == b"size")
            .and_then(|(_, v)| <[u8; 4]>::try_from(v).ok())
            .map(u32::from_le_bytes)
            .ok_or_else(|| truncated("no size field"))?;
        if u64::from(size) > MAX_CHUNK_BYTES {
            return Err(truncated(&format!("{size} bytes decompressed, more than the {MAX_CHUNK_BYTES} read")));
        }
        Ok(())
    }
}

/// The messages of some connections of a ROS 1 bag, a chunk at a time.
pub struct Ros1Stream {
    bag: Ros1Bag,
    conns: Vec<u32>,
    chunks: Vec<u64>,
    next: usize,
}

impl MessageStream for Ros1Stream {
    fn pump(&mut self, out: &mut dyn FnMut(u64, &[u8])) -> Result<bool, BagError> {
        let Some(&pos) = self.chunks.get(self.next) else { return Ok(false) };
        self.next += 1;
        self.bag.check_chunk(pos)?;
        let (bag, conns) = (&self.bag, &self.conns);
        guard(&bag.path, "reading a chunk", || -> Result<(), BagError> {
            let mut records = bag.bag.chunk_records();
            records.seek(pos).map_err(|e| bag.err(Some(pos), format!("chunk: {e}")))?;
            let chunk = match records.next() {
                Some(Ok(ChunkRecord::Chunk(c))) => c,
                Some(Ok(ChunkRecord::IndexData(_))) => {
                    return Err(bag.err(Some(pos), "the index points at index data, not a chunk".into()))
                }
                Some(Err(e)) => return Err(bag.err(Some(pos), format!("chunk: {e}"))),
                None => return Err(bag.err(Some(pos), "chunk missing".into())),
            };
            for rec in chunk.messages() {
                match rec.map_err(|e| bag.err(Some(pos), format!("message in chunk: {e}")))? {
                    MessageRecord::MessageData(m) if conns.contains(&m.conn_id) => out(m.time, m.data),
                    _ => {}
                }
            }
            Ok(())
        })??;
        Ok(true)
    }
}

/// `index_pos` from the bag header record, checked against the file's length.
fn bag_header_index_pos(file: &mut File, path: &Path, len: u64) -> Result<u64, BagError> {
    let bad = |reason: String| BagError::Container { path: path.to_path_buf(), offset: Some(MAGIC_LEN), reason };
    file.seek(SeekFrom::Start(MAGIC_LEN)).map_err(|source| BagError::Io { path: path.to_path_buf(), source })?;
    let header_len = read_u32(file).map_err(|_| bad("bag header cut short".into()))?;
    if header_len > 64 * 1024 {
        return Err(bad(format!("bag header of {header_len} bytes")));
    }
    let mut header = vec![0u8; header_len as usize];
    file.read_exact(&mut header).map_err(|_| bad("bag header cut short".into()))?;
    let index_pos = header_fields(&header)
        .find(|(name, _)| *name == b"index_pos")
        .and_then(|(_, v)| <[u8; 8]>::try_from(v).ok())
        .map(u64::from_le_bytes)
        .ok_or_else(|| bad("bag header without index_pos".into()))?;
    if index_pos == 0 {
        return Err(bad(
            "the bag has no index (still being recorded, or not closed): reindex it with `rosbag reindex`".into(),
        ));
    }
    if index_pos > len {
        return Err(BagError::Truncated { path: path.to_path_buf(), len, expected: index_pos });
    }
    Ok(index_pos)
}

/// A record header's `name=value` fields, each after its `uint32` length; stops at the first
/// that does not fit.
fn header_fields(mut h: &[u8]) -> impl Iterator<Item = (&[u8], &[u8])> {
    std::iter::from_fn(move || {
        let len = u32::from_le_bytes(h.get(..4)?.try_into().ok()?) as usize;
        let field = h.get(4..4 + len)?;
        h = &h[4 + len..];
        let eq = field.iter().position(|&b| b == b'=')?;
        Some((&field[..eq], &field[eq + 1..]))
    })
}

fn read_u32(r: &mut impl Read) -> std::io::Result<u32> {
    let mut b = [0u8; 4];
    r.read_exact(&mut b)?;
    Ok(u32::from_le_bytes(b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_fields_stop_at_garbage() {
        let mut h = Vec::new();
        for f in [&b"op=\x03"[..], b"index_pos=\x01\x00\x00\x00\x00\x00\x00\x00"] {
            h.extend((f.len() as u32).to_le_bytes());
            h.extend(f);
        }
        h.extend(1000u32.to_le_bytes());
        let fields: Vec<_> = header_fields(&h).collect();
        assert_eq!(fields.len(), 2);
        assert_eq!(fields[1].0, b"index_pos");
    }
}
