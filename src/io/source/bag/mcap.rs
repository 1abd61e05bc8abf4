//! MCAP files (ROS 2's default storage) through the `mcap` crate's sans-I/O readers: the
//! summary section at the end (channels, schemas, message counts) when the file has one,
//! and a linear reader fed from the file a request at a time for the messages, so memory
//! stays one record (or one chunk's decompressed window) deep whatever the file's length.
//! Chunks compressed with zstd or lz4 are read. Every read request is capped by the bytes
//! the file still has and by a record length limit, so a garbled length cannot allocate
//! gigabytes; a panic inside the crate is still caught ([`guard`]).

use std::collections::HashMap;
use std::fs::File;
use std::io::{Read, Seek};
use std::path::{Path, PathBuf};

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};

use super::{guard, BagError, Catalog, MessageStream, TopicEntry};

/// The longest record read, bytes (a 4096×4096 16-bit raw image is 32 MiB).
const RECORD_LIMIT: usize = 1 << 30;

/// A channel: its topic, schema name and message encoding.
#[derive(Clone, Debug)]
struct Channel {
    topic: String,
    schema: String,
    encoding: String,
}

/// An MCAP file read from start to end.
pub struct McapStream {
    path: PathBuf,
    file: File,
    len: u64,
    /// Bytes fed to the reader so far.
    pos: u64,
    reader: LinearReader,
    schemas: HashMap<u16, String>,
    channels: HashMap<u16, Channel>,
    /// The topic whose messages [`MessageStream::pump`] hands out (None: none, a scan).
    topic: Option<String>,
}

impl McapStream {
    /// Opens `path` at its start.
    ///
    /// # Errors
    /// [`BagError::Io`] when it cannot be read.
    pub fn open(path: &Path, topic: Option<&str>) -> Result<McapStream, BagError> {
        let io = |source| BagError::Io { path: path.to_path_buf(), source };
        let file = File::open(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        let reader =
            LinearReader::new_with_options(LinearReaderOptions::default().with_record_length_limit(RECORD_LIMIT));
        Ok(McapStream {
            path: path.to_path_buf(),
            file,
            len,
            pos: 0,
            reader,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            topic: topic.map(str::to_string),
        })
    }

    fn err(&self, reason: String) -> BagError {
        BagError::Container { path: self.path.clone(), offset: Some(self.pos), reason }
    }

    /// Reads on until `on_message` has been called once for the wanted topic (or, without
    /// one, for any message), or the file ends (false).
    fn advance(&mut self, on_message: &mut dyn FnMut(&Channel, u64, &[u8])) -> Result<bool, BagError> {
        let path = self.path.clone();
        guard(&path, "reading the MCAP file", || self.advance_unguarded(on_message))?
    }

    fn advance_unguarded(&mut self, on_message: &mut dyn FnMut(&Channel, u64, &[u8])) -> Result<bool, BagError> {
        loop {
            let Some(event) = self.reader.next_event() else { return Ok(false) };
            let event = match event {
                Ok(e) => e,
                Err(mcap::McapError::UnexpectedEof) => {
                    return Err(self.err("the file ends inside a record: truncated?".into()));
                }
                Err(e) => {
                    let reason = e.to_string();
                    return Err(self.err(reason));
                }
            };
            match event {
                LinearReadEvent::ReadRequest(need) => {
                    let left = usize::try_from(self.len.saturating_sub(self.pos)).unwrap_or(usize::MAX);
                    let buf = self.reader.insert(need.min(left));
                    let n = read_some(&mut self.file, buf)
                        .map_err(|source| BagError::Io { path: self.path.clone(), source })?;
                    self.reader.notify_read(n);
                    self.pos += n as u64;
                }
                // Attachments are never read: mcap 0.26 slices an attachment shorter than its
                // header and CRC out of bounds (a panic) instead of refusing it.
                LinearReadEvent::Record { opcode: mcap::records::op::ATTACHMENT, .. } => {}
                LinearReadEvent::Record { data, opcode } => {
                    let record = mcap::parse_record(opcode, data);
                    let record = match record {
                        Ok(r) => r,
                        Err(e) => {
                            let reason = format!("record 0x{opcode:02x}: {e}");
                            return Err(BagError::Container {
                                path: self.path.clone(),
                                offset: Some(self.pos),
                                reason,
                            });
                        }
                    };
                    match record {
                        Record::Schema { header, .. } => {
                            self.schemas.insert(header.id, header.name);
                        }
                        Record::Channel(c) => {
                            let schema = self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                            self.channels
                                .insert(c.id, Channel { topic: c.topic, schema, encoding: c.message_encoding });
                        }
                        Record::Message { header, data } => {
                            let Some(ch) = self.channels.get(&header.channel_id) else { continue };
                            if self.topic.as_deref().is_none_or(|t| t == ch.topic) {
                                on_message(ch, header.log_time, &data);
                                return Ok(true);
                            }
                        }
                        _ => {}
                    }
                }
            }
        }
    }
}

impl MessageStream for McapStream {
    fn pump(&mut self, out: &mut dyn FnMut(u64, &[u8])) -> Result<bool, BagError> {
        self.advance(&mut |_, t, d| out(t, d))
    }
}

/// Reads into `buf` until it is full or the file ends; the bytes read.
fn read_some(file: &mut File, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match file.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// The topics of an MCAP file: from its summary section when it has one with statistics
/// (`exact_times` false), else by reading every message.
///
/// # Errors
/// [`BagError`] when the file cannot be read to its end.
pub fn catalog(path: &Path, exact_times: bool) -> Result<Catalog, BagError> {
    if !exact_times {
        if let Some(c) = summary_catalog(path)? {
            return Ok(c);
        }
    }
    let mut stream = McapStream::open(path, None)?;
    let mut topics: Vec<TopicEntry> = Vec::new();
    let mut by_channel: HashMap<(String, String), usize> = HashMap::new();
    while stream.advance(&mut |ch, t, _| {
        let key = (ch.topic.clone(), ch.schema.clone());
        let k = *by_channel.entry(key).or_insert_with(|| {
            topics.push(TopicEntry::new(&ch.topic, &ch.schema, &ch.encoding));
            topics.len() - 1
        });
        topics[k].count += 1;
        topics[k].widen(t);
    })? {}
    // Channels without messages are topics too.
    for ch in stream.channels.values() {
        if !topics.iter().any(|t| t.topic == ch.topic) {
            topics.push(TopicEntry::new(&ch.topic, &ch.schema, &ch.encoding));
        }
    }
    topics.sort_by(|a, b| a.topic.cmp(&b.topic));
    Ok(Catalog { topics })
}

/// The topics from the summary section: `None` without one (or without statistics).
fn summary_catalog(path: &Path) -> Result<Option<Catalog>, BagError> {
    let io = |source| BagError::Io { path: path.to_path_buf(), source };
    let mut file = File::open(path).map_err(io)?;
    let len = file.metadata().map_err(io)?.len();
    // mcap 0.26 slices an attachment shorter than its CRC (a panic) wherever it parses one;
    // the summary section holds none in a well-formed file: such a summary is not used (the
    // catalog then comes from reading the whole file, which skips attachments).
    if summary_holds_attachment(&mut file, len).map_err(io)? {
        return Ok(None);
    }
    let mut reader = SummaryReader::new_with_options(
        SummaryReaderOptions::default().with_file_size(len).with_record_length_limit(RECORD_LIMIT),
    );
    let summary = guard(path, "reading the MCAP summary", || -> Result<Option<mcap::Summary>, BagError> {
        while let Some(event) = reader.next_event() {
            let Ok(event) = event else { return Ok(None) };
            match event {
                SummaryReadEvent::ReadRequest(need) => {
                    let n = read_some(&mut file, reader.insert(need)).map_err(io)?;
                    reader.notify_read(n);
                }
                SummaryReadEvent::SeekRequest(to) => {
                    let pos = file.seek(to).map_err(io)?;
                    reader.notify_seeked(pos);
                }
            }
        }
        Ok(reader.finish())
    })??;
    let Some(summary) = summary else { return Ok(None) };
    let Some(stats) = &summary.stats else { return Ok(None) };
    let mut topics: Vec<TopicEntry> = Vec::new();
    let mut ids: Vec<&u16> = summary.channels.keys().collect();
    ids.sort_unstable();
    for id in ids {
        let ch = &summary.channels[id];
        let schema = ch.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default();
        let k = match topics.iter().position(|t| t.topic == ch.topic) {
            Some(k) => k,
            None => {
                topics.push(TopicEntry::new(&ch.topic, &schema, &ch.message_encoding));
                topics.len() - 1
            }
        };
        topics[k].count += stats.channel_message_counts.get(id).copied().unwrap_or(0);
    }
    // The summary gives the file's time range only.
    for t in &mut topics {
        if t.count > 0 {
            t.widen(stats.message_start_time);
            t.widen(stats.message_end_time);
        }
    }
    topics.sort_by(|a, b| a.topic.cmp(&b.topic));
    Ok(Some(Catalog { topics }))
}

/// Whether the summary section the footer points at holds an attachment record (records are
/// an opcode, a little-endian u64 length and the body; the file ends with the footer record,
/// 29 bytes, and the 8-byte magic). A file without a footer or summary holds none.
fn summary_holds_attachment(file: &mut File, len: u64) -> std::io::Result<bool> {
    const FOOTER_RECORD: u64 = 1 + 8 + 20;
    const MAGIC: u64 = 8;
    const RECORD_HEAD: u64 = 1 + 8;
    let found = (|| {
        let Some(footer_at) = len.checked_sub(FOOTER_RECORD + MAGIC) else { return Ok(false) };
        let mut reader = std::io::BufReader::new(&mut *file);
        let mut footer = [0u8; FOOTER_RECORD as usize];
        reader.seek(std::io::SeekFrom::Start(footer_at))?;
        reader.read_exact(&mut footer)?;
        if footer[0] != mcap::records::op::FOOTER {
            return Ok(false);
        }
        let summary_start = u64::from_le_bytes(footer[9..17].try_into().unwrap_or_default());
        if summary_start == 0 || summary_start >= footer_at {
            return Ok(false);
        }
        let mut at = summary_start;
        let mut head = [0u8; RECORD_HEAD as usize];
        while at.checked_add(RECORD_HEAD).is_some_and(|end| end <= footer_at) {
            reader.seek(std::io::SeekFrom::Start(at))?;
            reader.read_exact(&mut head)?;
            if head[0] == mcap::records::op::ATTACHMENT {
                return Ok(true);
            }
            let body = u64::from_le_bytes(head[1..].try_into().unwrap_or_default());
            match at.checked_add(RECORD_HEAD).and_then(|a| a.checked_add(body)) {
                Some(next) => at = next,
                None => break,
            }
        }
        Ok(false)
    })();
    file.rewind()?;
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Found by fuzzing the MCAP reader: a summary section holding an attachment shorter
    /// than its CRC panicked inside mcap 0.26's summary reader.
    #[test]
    fn a_summary_holding_a_short_attachment_is_not_used_not_a_panic() {
        let record = |op: u8, body: &[u8]| [&[op][..], &(body.len() as u64).to_le_bytes(), body].concat();
        let text = |t: &str| [&(t.len() as u32).to_le_bytes()[..], t.as_bytes()].concat();
        let magic: &[u8] = b"\x89MCAP0\r\n";
        let header = record(mcap::records::op::HEADER, &[text("ros2"), text("")].concat());
        let end = record(mcap::records::op::DATA_END, &[0; 4]);
        let summary_start = (magic.len() + header.len() + end.len()) as u64;
        let attachment = record(mcap::records::op::ATTACHMENT, &[0u8; 32]);
        let footer_body = [&summary_start.to_le_bytes()[..], &[0u8; 12]].concat();
        let footer = record(mcap::records::op::FOOTER, &footer_body);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("summary-attachment.mcap");
        std::fs::write(&path, [magic, &header, &end, &attachment, &footer, magic].concat()).unwrap();
        let mut file = File::open(&path).unwrap();
        let len = file.metadata().unwrap().len();
        assert!(summary_holds_attachment(&mut file, len).unwrap());
        for with_counts in [false, true] {
            match catalog(&path, with_counts) {
                Ok(c) => assert!(c.topics.is_empty()),
                Err(e) => assert!(!matches!(e, BagError::Panicked { .. }), "{e}"),
            }
        }
    }

    /// A summary record whose length runs to the end of u64's range ends the scan, no overflow.
    #[test]
    fn a_summary_record_of_any_length_ends_the_scan() {
        let magic: &[u8] = b"\x89MCAP0\r\n";
        let summary_start = magic.len() as u64;
        let huge = [&[mcap::records::op::CHANNEL][..], &(u64::MAX - summary_start - 12).to_le_bytes()].concat();
        let footer_body = [&summary_start.to_le_bytes()[..], &[0u8; 12]].concat();
        let footer = [&[mcap::records::op::FOOTER][..], &20u64.to_le_bytes(), &footer_body].concat();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("huge-record.mcap");
        std::fs::write(&path, [magic, &huge, &[0u8; 16], &footer, magic].concat()).unwrap();
        let mut file = File::open(&path).unwrap();
        let len = file.metadata().unwrap().len();
        assert!(!summary_holds_attachment(&mut file, len).unwrap());
    }

    #[test]
    fn an_attachment_shorter_than_its_crc_is_skipped_not_a_panic() {
        let record = |op: u8, body: &[u8]| [&[op][..], &(body.len() as u64).to_le_bytes(), body].concat();
        let text = |t: &str| [&(t.len() as u32).to_le_bytes()[..], t.as_bytes()].concat();
        let magic: &[u8] = b"\x89MCAP0\r\n";
        // Two times, two empty strings and a zero data length: 32 bytes, no room for the CRC.
        let attachment = record(mcap::records::op::ATTACHMENT, &[0u8; 32]);
        let header = record(mcap::records::op::HEADER, &[text("ros2"), text("")].concat());
        let end = record(mcap::records::op::DATA_END, &[0; 4]);
        let footer = record(mcap::records::op::FOOTER, &[0; 20]);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("attachment.mcap");
        std::fs::write(&path, [magic, &header, &attachment, &end, &footer, magic].concat()).unwrap();
        for with_counts in [false, true] {
            match catalog(&path, with_counts) {
                Ok(c) => assert!(c.topics.is_empty()),
                Err(e) => assert!(!matches!(e, BagError::Panicked { .. }), "{e}"),
            }
        }
    }
}
