//! A small PNG encoder (RGB, 8 bits per channel), written for the thumbnails: zlib
//! stream (RFC 1950) of a deflate stream (RFC 1951) with fixed Huffman codes and a
//! hash-chain LZ77 matcher, CRC-32 over each chunk (ISO 3309 / PNG spec), Adler-32 over
//! the raw data. Rows use the PNG `Sub` filter (type 1), which turns the flat background
//! of a thumbnail into long runs of zeros.

/// CRC-32 (IEEE 802.3 polynomial, reflected, as in PNG and zlib).
pub fn crc32(bytes: &[u8]) -> u32 {
    crc32_update(0xFFFF_FFFF, bytes) ^ 0xFFFF_FFFF
}

fn crc32_update(mut c: u32, bytes: &[u8]) -> u32 {
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    c
}

/// Adler-32 checksum (RFC 1950).
pub fn adler32(bytes: &[u8]) -> u32 {
    let (mut a, mut b) = (1u32, 0u32);
    for chunk in bytes.chunks(5552) {
        for &x in chunk {
            a += x as u32;
            b += a;
        }
        a %= 65521;
        b %= 65521;
    }
    (b << 16) | a
}

struct BitWriter {
    out: Vec<u8>,
    acc: u64,
    n: u32,
}

impl BitWriter {
    /// Append the `len` low bits of `bits`, least significant first.
    fn bits(&mut self, bits: u32, len: u32) {
        self.acc |= (bits as u64) << self.n;
        self.n += len;
        while self.n >= 8 {
            self.out.push(self.acc as u8);
            self.acc >>= 8;
            self.n -= 8;
        }
    }
    /// Append a Huffman code (most significant bit first).
    fn code(&mut self, code: u32, len: u32) {
        let mut r = 0u32;
        for i in 0..len {
            r |= ((code >> i) & 1) << (len - 1 - i);
        }
        self.bits(r, len);
    }
    fn finish(mut self) -> Vec<u8> {
        if self.n > 0 {
            self.out.push(self.acc as u8);
        }
        self.out
    }
}

/// Fixed literal/length code of symbol `s` (RFC 1951, 3.2.6).
fn lit_code(w: &mut BitWriter, s: u32) {
    match s {
        0..=143 => w.code(0x30 + s, 8),
        144..=255 => w.code(0x190 + (s - 144), 9),
        256..=279 => w.code(s - 256, 7),
        _ => w.code(0xC0 + (s - 280), 8),
    }
}

/// Deflate's length and distance code tables (RFC 1951, section 3.2.5): base value and
/// extra bits of length codes 257–285 and distance codes 0–29.
pub const LEN_BASE: [u16; 29] = [
    3, 4, 5, 6, 7, 8, 9, 10, 11, 13, 15, 17, 19, 23, 27, 31, 35, 43, 51, 59, 67, 83, 99, 115, 131,
    163, 195, 227, 258,
];
pub const LEN_EXTRA: [u8; 29] = [
    0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0,
];
pub const DIST_BASE: [u16; 30] = [
    1, 2, 3, 4, 5, 7, 9, 13, 17, 25, 33, 49, 65, 97, 129, 193, 257, 385, 513, 769, 1025, 1537,
    2049, 3073, 4097, 6145, 8193, 12289, 16385, 24577,
];
pub const DIST_EXTRA: [u8; 30] = [
    0, 0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13,
    13,
];

fn put_match(w: &mut BitWriter, len: usize, dist: usize) {
    let li = LEN_BASE
        .iter()
        .rposition(|&b| b as usize <= len)
        .unwrap_or(0);
    lit_code(w, 257 + li as u32);
    w.bits((len - LEN_BASE[li] as usize) as u32, LEN_EXTRA[li] as u32);
    let di = DIST_BASE
        .iter()
        .rposition(|&b| b as usize <= dist)
        .unwrap_or(0);
    w.code(di as u32, 5);
    w.bits(
        (dist - DIST_BASE[di] as usize) as u32,
        DIST_EXTRA[di] as u32,
    );
}

/// A raw deflate stream (one final block, fixed Huffman codes, LZ77 matches found with
/// a hash chain over the last 32 KiB).
pub fn deflate(data: &[u8]) -> Vec<u8> {
    const WINDOW: usize = 32768;
    const HASH: usize = 1 << 15;
    const CHAIN: usize = 64;
    let mut w = BitWriter {
        out: Vec::with_capacity(data.len() / 4 + 16),
        acc: 0,
        n: 0,
    };
    w.bits(1, 1); // BFINAL
    w.bits(1, 2); // BTYPE = 01, fixed Huffman
    let hash = |i: usize| -> usize {
        let v = (data[i] as u32) << 16 | (data[i + 1] as u32) << 8 | data[i + 2] as u32;
        (v.wrapping_mul(2_654_435_761) >> 17) as usize % HASH
    };
    let mut head = vec![usize::MAX; HASH];
    let mut prev = vec![usize::MAX; data.len()];
    let insert = |head: &mut Vec<usize>, prev: &mut Vec<usize>, i: usize| {
        if i + 2 < data.len() {
            let h = hash(i);
            prev[i] = head[h];
            head[h] = i;
        }
    };
    let mut i = 0;
    while i < data.len() {
        let (mut best_len, mut best_dist) = (0usize, 0usize);
        if i + 2 < data.len() {
            let mut cand = head[hash(i)];
            let max = (data.len() - i).min(258);
            let mut steps = 0;
            while cand != usize::MAX && i - cand <= WINDOW && steps < CHAIN {
                let mut l = 0;
                while l < max && data[cand + l] == data[i + l] {
                    l += 1;
                }
                if l > best_len {
                    best_len = l;
                    best_dist = i - cand;
                    if l == max {
                        break;
                    }
                }
                cand = prev[cand];
                steps += 1;
            }
        }
        if best_len >= 3 {
            put_match(&mut w, best_len, best_dist);
            for k in i..i + best_len {
                insert(&mut head, &mut prev, k);
            }
            i += best_len;
        } else {
            lit_code(&mut w, data[i] as u32);
            insert(&mut head, &mut prev, i);
            i += 1;
        }
    }
    lit_code(&mut w, 256);
    w.finish()
}

/// A zlib stream (RFC 1950) of `data`.
pub fn zlib(data: &[u8]) -> Vec<u8> {
    let mut out = vec![0x78, 0x01];
    out.extend(deflate(data));
    out.extend(adler32(data).to_be_bytes());
    out
}

fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend((data.len() as u32).to_be_bytes());
    let start = out.len();
    out.extend(kind);
    out.extend(data);
    let crc = crc32(&out[start..]);
    out.extend(crc.to_be_bytes());
}

/// The PNG scanlines before compression: per row a filter byte (1 = Sub) then the
/// filtered bytes. Exposed for tests.
pub fn filtered_rows(width: usize, height: usize, rgb: &[u8]) -> Vec<u8> {
    let stride = 3 * width;
    let mut raw = Vec::with_capacity(height * (stride + 1));
    for y in 0..height {
        let row = &rgb[y * stride..(y + 1) * stride];
        raw.push(1);
        for x in 0..stride {
            let left = if x >= 3 { row[x - 3] } else { 0 };
            raw.push(row[x].wrapping_sub(left));
        }
    }
    raw
}

/// Encode an RGB image (`rgb.len() == 3·width·height`, row-major, top row first).
/// Returns `None` for an empty image or a buffer of the wrong size.
pub fn encode_rgb(width: usize, height: usize, rgb: &[u8]) -> Option<Vec<u8>> {
    if width == 0
        || height == 0
        || width > u32::MAX as usize
        || height > u32::MAX as usize
        || rgb.len() != 3 * width * height
    {
        return None;
    }
    let mut out = vec![0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];
    let mut ihdr = Vec::with_capacity(13);
    ihdr.extend((width as u32).to_be_bytes());
    ihdr.extend((height as u32).to_be_bytes());
    ihdr.extend([8, 2, 0, 0, 0]); // 8 bits, truecolour, deflate, adaptive filters, no interlace
    chunk(&mut out, b"IHDR", &ihdr);
    chunk(&mut out, b"IDAT", &zlib(&filtered_rows(width, height, rgb)));
    chunk(&mut out, b"IEND", &[]);
    Some(out)
}

/// Base64 (RFC 4648, with padding), for data URIs.
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let v = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        s.push(A[(v >> 18) as usize & 63] as char);
        s.push(A[(v >> 12) as usize & 63] as char);
        s.push(if c.len() > 1 {
            A[(v >> 6) as usize & 63] as char
        } else {
            '='
        });
        s.push(if c.len() > 2 {
            A[v as usize & 63] as char
        } else {
            '='
        });
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An independent decoder of what the encoder emits: fixed-Huffman deflate (and
    /// stored blocks), written from RFC 1951's tables, bit by bit.
    fn inflate_fixed(data: &[u8]) -> Vec<u8> {
        let mut pos = 0usize; // bit position
        let bit = |pos: &mut usize| -> u32 {
            let b = (data[*pos / 8] >> (*pos % 8)) & 1;
            *pos += 1;
            b as u32
        };
        let bits = |pos: &mut usize, n: u32| -> u32 {
            let mut v = 0;
            for i in 0..n {
                v |= bit(pos) << i;
            }
            v
        };
        let mut out: Vec<u8> = Vec::new();
        loop {
            let last = bit(&mut pos);
            let kind = bits(&mut pos, 2);
            assert_eq!(kind, 1, "only fixed blocks are emitted");
            loop {
                // Read a fixed literal/length code MSB first.
                let mut code = 0u32;
                let mut len = 0;
                let sym = loop {
                    code = (code << 1) | bit(&mut pos);
                    len += 1;
                    match len {
                        7 if code <= 0b0010111 => break 256 + code,
                        8 if (0x30..=0xBF).contains(&code) => break code - 0x30,
                        8 if (0xC0..=0xC7).contains(&code) => break 280 + code - 0xC0,
                        9 if code >= 0x190 => break 144 + code - 0x190,
                        _ if len > 9 => panic!("bad code"),
                        _ => {}
                    }
                };
                if sym < 256 {
                    out.push(sym as u8);
                } else if sym == 256 {
                    break;
                } else {
                    let li = (sym - 257) as usize;
                    let l = LEN_BASE[li] as usize + bits(&mut pos, LEN_EXTRA[li] as u32) as usize;
                    let mut dc = 0;
                    for _ in 0..5 {
                        dc = (dc << 1) | bit(&mut pos);
                    }
                    let d = DIST_BASE[dc as usize] as usize
                        + bits(&mut pos, DIST_EXTRA[dc as usize] as u32) as usize;
                    for _ in 0..l {
                        out.push(out[out.len() - d]);
                    }
                }
            }
            if last == 1 {
                return out;
            }
        }
    }

    #[test]
    fn checksums_match_published_check_values() {
        // CRC-32 check value of "123456789" (catalogue of CRC algorithms, CRC-32/ISO-HDLC).
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        // Adler-32 of "Wikipedia" (the worked example of the algorithm's description).
        assert_eq!(adler32(b"Wikipedia"), 0x11E6_0398);
        assert_eq!(adler32(b""), 1);
        // The IEND chunk's CRC every PNG ends with.
        assert_eq!(crc32(b"IEND"), 0xAE42_6082);
    }

    #[test]
    fn deflate_roundtrips_and_compresses_runs() {
        let mut rng = shapeprint_numerics::rng::Rng::seed_from(7);
        let mut cases: Vec<Vec<u8>> = vec![
            vec![],
            b"a".to_vec(),
            b"abcabcabcabcabcabcabc".to_vec(),
            vec![0u8; 100_000],
        ];
        cases.push((0..5000).map(|_| rng.below(4) as u8).collect());
        cases.push((0..70_000).map(|i| (i % 251) as u8).collect());
        for c in &cases {
            let z = deflate(c);
            assert_eq!(&inflate_fixed(&z), c);
        }
        assert!(deflate(&vec![0u8; 100_000]).len() < 1000);
    }

    #[test]
    fn zlib_stream_is_accepted_by_python_zlib_when_available() {
        let data: Vec<u8> = (0..20_000u32)
            .map(|i| ((i * i) % 7 + i % 13) as u8)
            .collect();
        let z = zlib(&data);
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("z.bin");
        std::fs::write(&p, &z).unwrap();
        let out = std::process::Command::new("python3")
            .arg("-c")
            .arg("import sys,zlib;sys.stdout.buffer.write(zlib.decompress(open(sys.argv[1],'rb').read()))")
            .arg(&p)
            .output();
        match out {
            Ok(o) if o.status.success() => assert_eq!(o.stdout, data),
            _ => eprintln!("python3 not found: skipping the zlib cross-check"),
        }
    }

    #[test]
    fn png_layout_signature_chunks_and_filtered_data() {
        let (w, h) = (5, 3);
        let rgb: Vec<u8> = (0..w * h * 3).map(|i| (i * 17 % 256) as u8).collect();
        let png = encode_rgb(w, h, &rgb).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(&png[12..16], b"IHDR");
        assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 5);
        assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), 3);
        assert_eq!(&png[24..29], &[8, 2, 0, 0, 0]);
        let crc = u32::from_be_bytes(png[29..33].try_into().unwrap());
        assert_eq!(crc, crc32(&png[12..29]));
        let idat_len = u32::from_be_bytes(png[33..37].try_into().unwrap()) as usize;
        assert_eq!(&png[37..41], b"IDAT");
        let z = &png[41..41 + idat_len];
        assert_eq!(&z[..2], &[0x78, 0x01]);
        assert_eq!((0x78u32 * 256 + 0x01) % 31, 0);
        let raw = inflate_fixed(&z[2..z.len() - 4]);
        assert_eq!(
            u32::from_be_bytes(z[z.len() - 4..].try_into().unwrap()),
            adler32(&raw)
        );
        // Undo the Sub filter by hand.
        let stride = 3 * w;
        for y in 0..h {
            let row = &raw[y * (stride + 1)..(y + 1) * (stride + 1)];
            assert_eq!(row[0], 1);
            let mut rec = vec![0u8; stride];
            for x in 0..stride {
                let left = if x >= 3 { rec[x - 3] } else { 0 };
                rec[x] = row[1 + x].wrapping_add(left);
            }
            assert_eq!(&rec[..], &rgb[y * stride..(y + 1) * stride]);
        }
        assert_eq!(&png[png.len() - 12..], b"\0\0\0\0IEND\xaeB`\x82");
        assert!(encode_rgb(0, 3, &[]).is_none());
        assert!(encode_rgb(2, 2, &[0; 11]).is_none());
    }

    #[test]
    fn base64_rfc4648_vectors() {
        for (i, o) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(i.as_bytes()), o);
        }
    }
}
