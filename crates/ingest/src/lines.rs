//! A line reader with a bounded line length: memory stays bounded whatever the input.

use std::io::BufRead;

/// What one call of [`LineReader::next_line`] found.
pub(crate) enum Line<'a> {
    /// A complete line (without `\n` or `\r\n`).
    Text(&'a str),
    /// A line longer than the limit (its bytes were discarded up to the newline).
    TooLong,
    /// A line that is not UTF-8.
    NotUtf8,
}

/// Reads `\n`-terminated lines from a [`BufRead`] into one reused buffer of at most
/// `max_bytes` bytes; longer lines are reported (and skipped) without being stored.
pub(crate) struct LineReader<R> {
    inner: R,
    buf: Vec<u8>,
    line: u64,
    max_bytes: usize,
}

impl<R: BufRead> LineReader<R> {
    pub(crate) fn new(inner: R, max_bytes: usize) -> Self {
        Self {
            inner,
            buf: Vec::with_capacity(max_bytes.min(4096)),
            line: 0,
            max_bytes,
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

    /// The next line, or `None` at the end of the input.
    pub(crate) fn next_line(&mut self) -> std::io::Result<Option<(u64, Line<'_>)>> {
        self.buf.clear();
        let mut too_long = false;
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
                break;
            }
            any = true;
            let (chunk, found) = match avail.iter().position(|&b| b == b'\n') {
                Some(i) => (&avail[..i], Some(i + 1)),
                None => (avail, None),
            };
            if !too_long {
                if self.buf.len() + chunk.len() > self.max_bytes {
                    too_long = true;
                    self.buf.clear();
                } else {
                    self.buf.extend_from_slice(chunk);
                }
            }
            let n = found.unwrap_or(avail.len());
            self.inner.consume(n);
            if found.is_some() {
                break;
            }
        }
        self.line += 1;
        if too_long {
            return Ok(Some((self.line, Line::TooLong)));
        }
        if self.buf.last() == Some(&b'\r') {
            self.buf.pop();
        }
        match std::str::from_utf8(&self.buf) {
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
        let mut data = vec![b'x'; 10_000];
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
}
