//! A line reader with a bounded line length: memory stays bounded whatever the input.

use std::io::BufRead;

/// What one call of [`LineReader::next_line`] found.
pub(crate) enum Line<'a> {
    /// A complete line (without `\n` or `\r\n`).
    Text(&'a str),
    /// A line longer than the limit: reported as soon as the limit is passed, without reading
    /// the rest of the line; the next call discards that rest (see [`LineReader::next_line`]).
    TooLong,
    /// A line that is not UTF-8.
    NotUtf8,
}

/// A [`LineReader`] with a Debug impl that does not print the input.
pub(crate) struct LineReaderDebug<R>(pub(crate) LineReader<R>);
impl<R> std::fmt::Debug for LineReaderDebug<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("LineReader")
    }
}

/// The UTF-8 byte-order mark, which spreadsheets and some editors write at the start of a file.
const BOM: &[u8] = b"\xEF\xBB\xBF";

/// How much longer than its limit a line may be and still be skipped: a line that has no
/// line end within `SKIP_FACTOR * max_bytes` bytes ends the input with an error instead.
pub(crate) const SKIP_FACTOR: usize = 64;

/// Reads `\n`-terminated lines from a [`BufRead`] into one reused buffer of at most
/// `max_bytes` bytes; longer lines are reported (and skipped) without being stored.
///
/// Memory and time per line are bounded: a line is reported too long as soon as it passes
/// `max_bytes` (a reader that refuses it reads no further); a reader that skips it has the
/// rest discarded at the next call, up to [`SKIP_FACTOR`] times the limit, beyond which the
/// input is refused as having no line ends (binary data, or a device such as `/dev/zero`).
///
/// A UTF-8 byte-order mark at the start of the input (line 1) is dropped, so every reader
/// accepts the files that spreadsheets save as "CSV UTF-8"; columns count from after it.
pub(crate) struct LineReader<R> {
    inner: R,
    buf: Vec<u8>,
    /// Where the line last returned starts in `buf` (3 after a byte-order mark, else 0).
    start: usize,
    line: u64,
    max_bytes: usize,
    /// The line last returned ended at the end of the input without a `\n`.
    unterminated: bool,
    /// The line last returned was too long and its rest is not yet read.
    rest_pending: bool,
}

impl<R: BufRead> LineReader<R> {
    pub(crate) fn new(inner: R, max_bytes: usize) -> Self {
        Self {
            inner,
            buf: Vec::with_capacity(max_bytes.min(4096)),
            start: 0,
            line: 0,
            max_bytes,
            unterminated: false,
            rest_pending: false,
        }
    }

    /// The number of the line last returned, 1-based (0 before the first).
    pub(crate) fn line(&self) -> u64 {
        self.line
    }

    /// The longest line stored, bytes.
    pub(crate) fn max_bytes(&self) -> usize {
        self.max_bytes
    }

    /// The bytes of the line last returned, without its line end and byte-order mark: the
    /// text of a [`Line::Text`], the raw bytes of a [`Line::NotUtf8`] (so that a reader can
    /// tell a comment line in another encoding from data), empty after a [`Line::TooLong`].
    pub(crate) fn bytes(&self) -> &[u8] {
        &self.buf[self.start.min(self.buf.len())..]
    }

    /// True when the line last returned is the last of the input and has no `\n`: a file
    /// whose writer stopped mid-line (an interrupted copy or recording) ends like this.
    pub(crate) fn unterminated(&self) -> bool {
        self.unterminated
    }

    /// Discards the rest of a too-long line, up to its `\n`.
    ///
    /// # Errors
    /// No line end within [`SKIP_FACTOR`] times the limit (an `InvalidData` error naming the
    /// line and both sizes), or a read error.
    fn discard_rest(&mut self) -> std::io::Result<()> {
        let cap = self.max_bytes.saturating_mul(SKIP_FACTOR);
        let mut discarded = self.max_bytes;
        loop {
            let avail = match self.inner.fill_buf() {
                Ok(a) => a,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e),
            };
            if avail.is_empty() {
                return Ok(());
            }
            let (n, found) = match avail.iter().position(|&b| b == b'\n') {
                Some(i) => (i + 1, true),
                None => (avail.len(), false),
            };
            self.inner.consume(n);
            // The line's bytes, without its `\n`: the same bound whatever the buffer size.
            discarded = discarded.saturating_add(n - usize::from(found));
            if discarded <= cap && found {
                return Ok(());
            }
            if discarded > cap {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidData,
                    format!(
                        "line {} is longer than {} bytes and has no line end within {cap} \
                         bytes: binary data, or a device such as /dev/zero, not lines of text",
                        self.line, self.max_bytes
                    ),
                ));
            }
        }
    }

    /// The next line, or `None` at the end of the input.
    ///
    /// # Errors
    /// A read error, or the rest of a too-long line returned before has no line end within
    /// [`SKIP_FACTOR`] times the limit (`InvalidData`).
    pub(crate) fn next_line(&mut self) -> std::io::Result<Option<(u64, Line<'_>)>> {
        self.buf.clear();
        self.start = 0;
        self.unterminated = false;
        if std::mem::take(&mut self.rest_pending) {
            self.discard_rest()?;
        }
        let mut any = false;
        loop {
            let avail = match self.inner.fill_buf() {
                Ok(a) => a,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e),
            };
            if avail.is_empty() {
                if !any {
                    return Ok(None);
                }
                self.unterminated = true;
                break;
            }
            any = true;
            let (chunk, found) = match avail.iter().position(|&b| b == b'\n') {
                Some(i) => (&avail[..i], Some(i + 1)),
                None => (avail, None),
            };
            if self.buf.len() + chunk.len() > self.max_bytes {
                // Reported now, however long the rest is: a reader that refuses the line
                // reads no further.
                let take = self.max_bytes - self.buf.len();
                self.inner.consume(take);
                self.buf.clear();
                self.line += 1;
                self.rest_pending = true;
                return Ok(Some((self.line, Line::TooLong)));
            }
            self.buf.extend_from_slice(chunk);
            let n = found.unwrap_or(avail.len());
            self.inner.consume(n);
            if found.is_some() {
                break;
            }
        }
        self.line += 1;
        if self.buf.last() == Some(&b'\r') {
            self.buf.pop();
        }
        if self.line == 1 && self.buf.starts_with(BOM) {
            self.start = BOM.len();
        }
        match std::str::from_utf8(&self.buf[self.start..]) {
            Ok(s) => Ok(Some((self.line, Line::Text(s)))),
            Err(_) => Ok(Some((self.line, Line::NotUtf8))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounded_lines() {
        let data = b"ab\r\ncdefgh\n\nxyz";
        let mut r = LineReader::new(&data[..], 4);
        assert!(matches!(
            r.next_line().unwrap(),
            Some((1, Line::Text("ab")))
        ));
        assert!(matches!(r.next_line().unwrap(), Some((_, Line::TooLong))));
        assert!(matches!(r.next_line().unwrap(), Some((_, Line::Text("")))));
        assert!(matches!(
            r.next_line().unwrap(),
            Some((4, Line::Text("xyz")))
        ));
        assert_eq!(r.line(), 4);
        assert!(r.next_line().unwrap().is_none());
    }

    #[test]
    fn long_line_across_small_buffers() {
        let mut data = vec![b'x'; 6_000];
        data.push(b'\n');
        data.extend_from_slice(b"ok\n");
        let r = std::io::BufReader::with_capacity(7, &data[..]);
        let mut r = LineReader::new(r, 100);
        assert!(matches!(r.next_line().unwrap(), Some((_, Line::TooLong))));
        assert!(matches!(
            r.next_line().unwrap(),
            Some((_, Line::Text("ok")))
        ));
        assert!(r.buf.capacity() < 1000);
    }

    #[test]
    fn a_byte_order_mark_is_dropped_on_line_1_only() {
        let data = b"\xEF\xBB\xBFab\n\xEF\xBB\xBFcd\n";
        let mut r = LineReader::new(&data[..], 64);
        assert!(matches!(
            r.next_line().unwrap(),
            Some((1, Line::Text("ab")))
        ));
        assert_eq!(r.bytes(), b"ab");
        // Elsewhere it is a character of the line (U+FEFF), for the reader to judge.
        assert!(matches!(
            r.next_line().unwrap(),
            Some((2, Line::Text("\u{feff}cd")))
        ));
        // A line that is only the mark is empty.
        let mut r = LineReader::new(&b"\xEF\xBB\xBF\r\nx"[..], 64);
        assert!(matches!(r.next_line().unwrap(), Some((1, Line::Text("")))));
    }

    #[test]
    fn raw_bytes_of_a_line_that_is_not_utf8_and_a_missing_last_line_end() {
        let data = b"# Temperatur 20\xB0C\nlast";
        let mut r = LineReader::new(&data[..], 64);
        assert!(matches!(r.next_line().unwrap(), Some((1, Line::NotUtf8))));
        assert_eq!(r.bytes(), b"# Temperatur 20\xB0C");
        assert!(!r.unterminated());
        assert!(matches!(
            r.next_line().unwrap(),
            Some((2, Line::Text("last")))
        ));
        assert!(r.unterminated());
        assert!(r.next_line().unwrap().is_none());
        // A too-long line keeps no bytes.
        let mut r = LineReader::new(&[b'x'; 100][..], 16);
        assert!(matches!(r.next_line().unwrap(), Some((1, Line::TooLong))));
        assert!(r.bytes().is_empty());
        assert!(r.next_line().unwrap().is_none());
    }

    /// An endless input without line ends (`/dev/zero`): the first line is reported too long
    /// after `max_bytes` bytes, and skipping it ends with an error after `SKIP_FACTOR` times
    /// that, instead of reading for ever.
    #[test]
    fn an_endless_line_is_reported_at_the_limit_and_refused_when_skipped() {
        let mut r = LineReader::new(std::io::BufReader::new(std::io::repeat(0)), 64);
        assert!(matches!(r.next_line().unwrap(), Some((1, Line::TooLong))));
        let e = match r.next_line() {
            Err(e) => e,
            Ok(_) => panic!("an endless line was skipped"),
        };
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidData);
        assert_eq!(
            e.to_string(),
            format!(
                "line 1 is longer than 64 bytes and has no line end within {} bytes: binary \
                 data, or a device such as /dev/zero, not lines of text",
                64 * SKIP_FACTOR
            )
        );
        // A long line that ends within the bound is skipped, and the next line read.
        let mut data = vec![b'x'; 64 * SKIP_FACTOR - 1];
        data.extend_from_slice(b"\nok\n");
        let mut r = LineReader::new(std::io::BufReader::with_capacity(100, &data[..]), 64);
        assert!(matches!(r.next_line().unwrap(), Some((1, Line::TooLong))));
        assert!(matches!(
            r.next_line().unwrap(),
            Some((2, Line::Text("ok")))
        ));
    }
}
