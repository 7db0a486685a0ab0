//! A chunk's records as one lz4 frame (<https://github.com/lz4/lz4/blob/dev/doc/lz4_Frame_format.md>):
//! independent blocks of at most 256 KiB, each compressed by liblz4's block compressor at
//! [`ACCELERATION`], no content or block checksums (the MCAP chunk record's CRC-32 of the
//! uncompressed records covers them). Written here rather than through the lz4 crate's
//! frame encoder so that the acceleration can be chosen and the frame goes straight into a
//! reused buffer.

use std::io;

use lz4::block::{CompressionMode, compress_bound, compress_to_buffer};

/// liblz4's acceleration of the block compressor: 1, its default. Higher values did not pay
/// on a tracking run's log (200,000 samples): 2, 4 and 8 grew the file by 3, 6 and 14 %
/// and took no less CPU time (the digits of the floats compress little at any setting).
pub(crate) const ACCELERATION: i32 = 1;

/// Largest block, bytes (the frame descriptor's block maximum size 5: 256 KiB).
const BLOCK: usize = 256 << 10;

/// FLG: version 01, independent blocks, no block checksum, no content size, no content
/// checksum, no dictionary.
const FLG: u8 = 0b0110_0000;
/// BD: block maximum size 5 (256 KiB).
const BD: u8 = 5 << 4;

/// XXH32 (seed 0) of a short input (under 16 bytes), for the descriptor's header checksum.
const fn xxh32_short(input: &[u8]) -> u32 {
    const P1: u32 = 2_654_435_761;
    const P2: u32 = 2_246_822_519;
    const P3: u32 = 3_266_489_917;
    const P4: u32 = 668_265_263;
    const P5: u32 = 374_761_393;
    let mut h = P5.wrapping_add(input.len() as u32);
    let mut i = 0;
    while i + 4 <= input.len() {
        let w = u32::from_le_bytes([input[i], input[i + 1], input[i + 2], input[i + 3]]);
        h = h
            .wrapping_add(w.wrapping_mul(P3))
            .rotate_left(17)
            .wrapping_mul(P4);
        i += 4;
    }
    while i < input.len() {
        h = h
            .wrapping_add((input[i] as u32).wrapping_mul(P5))
            .rotate_left(11)
            .wrapping_mul(P1);
        i += 1;
    }
    h ^= h >> 15;
    h = h.wrapping_mul(P2);
    h ^= h >> 13;
    h = h.wrapping_mul(P3);
    h ^= h >> 16;
    h
}

/// Magic number, FLG, BD and the header checksum (the second byte of XXH32 of FLG and BD).
const HEADER: [u8; 7] = {
    let m = 0x184D_2204_u32.to_le_bytes();
    let hc = (xxh32_short(&[FLG, BD]) >> 8) as u8;
    [m[0], m[1], m[2], m[3], FLG, BD, hc]
};

/// Replaces `out` with the lz4 frame of `data`.
///
/// # Errors
/// liblz4 fails (it does not with a large enough buffer).
pub(crate) fn compress_frame(data: &[u8], out: &mut Vec<u8>) -> io::Result<()> {
    out.clear();
    out.extend_from_slice(&HEADER);
    let mode = Some(CompressionMode::FAST(ACCELERATION));
    for block in data.chunks(BLOCK) {
        let at = out.len();
        let bound = compress_bound(block.len())?;
        out.resize(at + 4 + bound, 0);
        let n = compress_to_buffer(block, mode, false, &mut out[at + 4..])?;
        if n < block.len() {
            out[at..at + 4].copy_from_slice(&(n as u32).to_le_bytes());
            out.truncate(at + 4 + n);
        } else {
            // Stored: the block's size with the high bit set, then the block itself.
            out[at..at + 4].copy_from_slice(&(block.len() as u32 | 1 << 31).to_le_bytes());
            out.truncate(at + 4);
            out.extend_from_slice(block);
        }
    }
    out.extend_from_slice(&0_u32.to_le_bytes());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{Read, Write};

    #[test]
    fn the_header_is_the_lz4_crates_and_frames_decode() {
        let mut e = lz4::EncoderBuilder::new()
            .block_size(lz4::BlockSize::Max256KB)
            .block_mode(lz4::BlockMode::Independent)
            .checksum(lz4::ContentChecksum::NoChecksum)
            .block_checksum(lz4::liblz4::BlockChecksum::NoBlockChecksum)
            .build(Vec::new())
            .unwrap();
        e.write_all(b"x").unwrap();
        let (theirs, r) = e.finish();
        r.unwrap();
        assert_eq!(theirs[..7], HEADER);
        let mut text: Vec<u8> = Vec::new();
        let mut x = 1_u64;
        while text.len() < 700_000 {
            x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            write!(text, "{{\"x\":{}}}", (x >> 11) as f64 * 1e-16).unwrap();
        }
        let noise: Vec<u8> = (0..300_000)
            .map(|_| {
                x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                (x >> 56) as u8
            })
            .collect();
        for data in [&b""[..], b"abc", &text, &noise] {
            let mut frame = Vec::new();
            compress_frame(data, &mut frame).unwrap();
            let mut back = Vec::new();
            lz4::Decoder::new(&frame[..])
                .unwrap()
                .read_to_end(&mut back)
                .unwrap();
            assert_eq!(back, data);
        }
    }
}
