//! Shared by the browser tests: find headless Chromium, run it offline (screenshot or
//! DOM dump), decode its PNG screenshots (an inflate with dynamic Huffman codes and the
//! five PNG filters, written here from RFC 1951 and the PNG specification), and read the
//! report page's status line and score table.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// The first headless Chromium on PATH (or $SHAPEPRINT_BROWSER).
pub fn browser() -> Option<PathBuf> {
    if let Ok(b) = std::env::var("SHAPEPRINT_BROWSER") {
        return Some(PathBuf::from(b));
    }
    let path = std::env::var_os("PATH")?;
    for name in [
        "chromium-headless-shell",
        "chromium",
        "chromium-browser",
        "google-chrome",
    ] {
        for dir in std::env::split_paths(&path) {
            let p = dir.join(name);
            if p.is_file() {
                return Some(p);
            }
        }
    }
    None
}

/// The browser, or a printed skip notice.
pub fn browser_or_skip(test: &str) -> Option<PathBuf> {
    let b = browser();
    if b.is_none() {
        eprintln!(
            "SKIPPED {test}: no headless Chromium found (install with tests/browser/install.sh, \
             or set SHAPEPRINT_BROWSER)"
        );
    }
    b
}

fn base_command(browser: &Path, profile: &Path) -> Command {
    let mut c = Command::new(browser);
    c.arg("--no-sandbox")
        .arg("--enable-unsafe-swiftshader")
        .arg("--virtual-time-budget=5000")
        .arg("--window-size=1200,900")
        .arg("--hide-scrollbars")
        // No network: no proxy that works, no name resolution.
        .arg("--proxy-server=http://127.0.0.1:9")
        .arg("--host-resolver-rules=MAP * ~NOTFOUND")
        .arg("--disable-background-networking")
        .arg(format!("--user-data-dir={}", profile.display()));
    c
}

/// The page's URL with `hash`, plus `debug` (which shows the status line the tests read).
fn url(page: &Path, hash: &str) -> String {
    let abs = std::fs::canonicalize(page).unwrap();
    let hash = match hash.strip_prefix('#') {
        Some(rest) if !rest.is_empty() => format!("#{rest}&debug"),
        _ => "#debug".to_string(),
    };
    format!("file://{}{hash}", abs.display())
}

/// The DOM after the page's scripts ran.
pub fn dump_dom(browser: &Path, page: &Path, hash: &str) -> String {
    let profile = tempfile::tempdir().unwrap();
    let o = base_command(browser, profile.path())
        .arg("--dump-dom")
        .arg(url(page, hash))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A screenshot of the window (1200×900), decoded.
pub fn screenshot(browser: &Path, page: &Path, hash: &str) -> Rgba {
    let profile = tempfile::tempdir().unwrap();
    let shot = profile.path().join("shot.png");
    let o = base_command(browser, profile.path())
        .arg(format!("--screenshot={}", shot.display()))
        .arg(url(page, hash))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    decode_png(&std::fs::read(&shot).unwrap())
}

/// The text of `<p id="status">` in a DOM dump.
pub fn status_line(dom: &str) -> String {
    let start = dom.find("id=\"status\"").expect("no status line");
    let rest = &dom[start..];
    let gt = rest.find('>').unwrap();
    let end = rest.find("</p>").unwrap();
    unescape(&rest[gt + 1..end])
}

/// `key=value` of the status line.
pub fn status_value(status: &str, key: &str) -> String {
    status
        .split("; ")
        .find_map(|p| p.strip_prefix(&format!("{key}=")))
        .unwrap_or_else(|| panic!("no {key} in {status}"))
        .split(" — ")
        .next()
        .unwrap()
        .to_string()
}

/// x, y, w, h of a `*rect=` entry.
pub fn status_rect(status: &str, key: &str) -> (usize, usize, usize, usize) {
    let v: Vec<usize> = status_value(status, key)
        .split(',')
        .map(|x| x.parse::<f64>().unwrap().max(0.0) as usize)
        .collect();
    (v[0], v[1], v[2], v[3])
}

pub fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&#39;", "'")
        .replace("&nbsp;", "\u{a0}")
        .replace("&amp;", "&")
}

fn strip_tags(s: &str) -> String {
    let mut out = String::new();
    let mut in_tag = false;
    for c in s.chars() {
        match c {
            '<' => in_tag = true,
            '>' => in_tag = false,
            c if !in_tag => out.push(c),
            _ => {}
        }
    }
    unescape(&out)
}

/// Rows (header first) of `<table id="scores">`: the text of each cell.
pub fn score_table(html: &str) -> Vec<Vec<String>> {
    let start = html.find("<table id=\"scores\"").expect("no score table");
    let end = start + html[start..].find("</table>").unwrap();
    let t = &html[start..end];
    let mut rows = Vec::new();
    for tr in t.split("<tr").skip(1) {
        let tr = &tr[..tr.find("</tr>").unwrap_or(tr.len())];
        let mut cells = Vec::new();
        for part in tr.split("<t").skip(1) {
            if !(part.starts_with('d') || part.starts_with('h')) {
                continue;
            }
            let gt = part.find('>').unwrap();
            let body = &part[gt + 1..];
            let close = body.find("</t").unwrap_or(body.len());
            cells.push(strip_tags(&body[..close]));
        }
        rows.push(cells);
    }
    rows
}

/// Rows (header first) of a CSV file.
pub fn csv_rows(path: &Path) -> Vec<Vec<String>> {
    let mut r = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_path(path)
        .unwrap();
    r.records()
        .map(|x| x.unwrap().iter().map(|s| s.to_string()).collect())
        .collect()
}

// ---- PNG decoding -------------------------------------------------------------------

/// An RGBA image.
pub struct Rgba {
    pub width: usize,
    pub height: usize,
    pub px: Vec<[u8; 4]>,
}

impl Rgba {
    pub fn at(&self, x: usize, y: usize) -> [u8; 4] {
        self.px[y * self.width + x]
    }
}

struct Bits<'a> {
    d: &'a [u8],
    pos: usize,
}

impl Bits<'_> {
    fn bit(&mut self) -> u32 {
        let b = (self.d[self.pos / 8] >> (self.pos % 8)) & 1;
        self.pos += 1;
        b as u32
    }
    fn bits(&mut self, n: u32) -> u32 {
        let mut v = 0;
        for i in 0..n {
            v |= self.bit() << i;
        }
        v
    }
}

/// Canonical Huffman decoding table: (counts per length, symbols sorted by code).
struct Huffman {
    counts: [u16; 16],
    symbols: Vec<u16>,
}

impl Huffman {
    fn new(lengths: &[u8]) -> Huffman {
        let mut counts = [0u16; 16];
        for &l in lengths {
            counts[l as usize] += 1;
        }
        counts[0] = 0;
        let mut offs = [0u16; 16];
        for i in 1..16 {
            offs[i] = offs[i - 1] + counts[i - 1];
        }
        let mut symbols = vec![0u16; lengths.len()];
        for (s, &l) in lengths.iter().enumerate() {
            if l != 0 {
                symbols[offs[l as usize] as usize] = s as u16;
                offs[l as usize] += 1;
            }
        }
        Huffman { counts, symbols }
    }
    fn decode(&self, b: &mut Bits<'_>) -> u16 {
        let (mut code, mut first, mut index) = (0i32, 0i32, 0i32);
        for len in 1..16 {
            code |= b.bit() as i32;
            let count = self.counts[len] as i32;
            if code - count < first {
                return self.symbols[(index + (code - first)) as usize];
            }
            index += count;
            first += count;
            first <<= 1;
            code <<= 1;
        }
        panic!("bad Huffman code");
    }
}

// RFC 1951's length/distance tables: the library's (they are the standard's data, not
// logic under test; the decoder below is independent of the encoder).
use shapeprint::render::png::{
    DIST_BASE as DBASE, DIST_EXTRA as DEXT, LEN_BASE as LBASE, LEN_EXTRA as LEXT,
};

/// Inflate a raw deflate stream (RFC 1951: stored, fixed and dynamic blocks).
pub fn inflate(d: &[u8]) -> Vec<u8> {
    let mut b = Bits { d, pos: 0 };
    let mut out = Vec::new();
    loop {
        let last = b.bit();
        match b.bits(2) {
            0 => {
                b.pos = b.pos.div_ceil(8) * 8;
                let i = b.pos / 8;
                let len = u16::from_le_bytes([d[i], d[i + 1]]) as usize;
                out.extend_from_slice(&d[i + 4..i + 4 + len]);
                b.pos = (i + 4 + len) * 8;
            }
            kind => {
                let (lit, dist) = if kind == 1 {
                    let mut l = [0u8; 288];
                    for (i, x) in l.iter_mut().enumerate() {
                        *x = match i {
                            0..=143 => 8,
                            144..=255 => 9,
                            256..=279 => 7,
                            _ => 8,
                        };
                    }
                    (Huffman::new(&l), Huffman::new(&[5u8; 30]))
                } else {
                    let hlit = b.bits(5) as usize + 257;
                    let hdist = b.bits(5) as usize + 1;
                    let hclen = b.bits(4) as usize + 4;
                    const ORDER: [usize; 19] = [
                        16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15,
                    ];
                    let mut cl = [0u8; 19];
                    for &o in ORDER.iter().take(hclen) {
                        cl[o] = b.bits(3) as u8;
                    }
                    let clh = Huffman::new(&cl);
                    let mut lens = Vec::with_capacity(hlit + hdist);
                    while lens.len() < hlit + hdist {
                        match clh.decode(&mut b) {
                            s @ 0..=15 => lens.push(s as u8),
                            16 => {
                                let p = *lens.last().unwrap();
                                let n = 3 + b.bits(2) as usize;
                                lens.extend(std::iter::repeat_n(p, n));
                            }
                            17 => {
                                let n = 3 + b.bits(3) as usize;
                                lens.extend(std::iter::repeat_n(0, n));
                            }
                            _ => {
                                let n = 11 + b.bits(7) as usize;
                                lens.extend(std::iter::repeat_n(0, n));
                            }
                        }
                    }
                    (Huffman::new(&lens[..hlit]), Huffman::new(&lens[hlit..]))
                };
                loop {
                    let s = lit.decode(&mut b) as usize;
                    if s < 256 {
                        out.push(s as u8);
                    } else if s == 256 {
                        break;
                    } else {
                        let l = LBASE[s - 257] as usize + b.bits(LEXT[s - 257] as u32) as usize;
                        let ds = dist.decode(&mut b) as usize;
                        let dd = DBASE[ds] as usize + b.bits(DEXT[ds] as u32) as usize;
                        for _ in 0..l {
                            out.push(out[out.len() - dd]);
                        }
                    }
                }
            }
        }
        if last == 1 {
            return out;
        }
    }
}

/// Decode an 8-bit RGB or RGBA, non-interlaced PNG.
pub fn decode_png(png: &[u8]) -> Rgba {
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let mut pos = 8;
    let (mut w, mut h, mut ct) = (0usize, 0usize, 0u8);
    let mut idat = Vec::new();
    while pos < png.len() {
        let len = u32::from_be_bytes(png[pos..pos + 4].try_into().unwrap()) as usize;
        let kind = &png[pos + 4..pos + 8];
        let data = &png[pos + 8..pos + 8 + len];
        match kind {
            b"IHDR" => {
                w = u32::from_be_bytes(data[0..4].try_into().unwrap()) as usize;
                h = u32::from_be_bytes(data[4..8].try_into().unwrap()) as usize;
                assert_eq!(data[8], 8, "8-bit only");
                ct = data[9];
                assert!(ct == 2 || ct == 6, "colour type {ct}");
                assert_eq!(data[12], 0, "no interlace");
            }
            b"IDAT" => idat.extend_from_slice(data),
            _ => {}
        }
        pos += 12 + len;
    }
    let raw = inflate(&idat[2..]);
    let bpp = if ct == 6 { 4 } else { 3 };
    let stride = w * bpp;
    let mut img = vec![0u8; h * stride];
    for y in 0..h {
        let f = raw[y * (stride + 1)];
        let line = &raw[y * (stride + 1) + 1..(y + 1) * (stride + 1)];
        for x in 0..stride {
            let a = if x >= bpp {
                img[y * stride + x - bpp] as i32
            } else {
                0
            };
            let b = if y > 0 {
                img[(y - 1) * stride + x] as i32
            } else {
                0
            };
            let c = if x >= bpp && y > 0 {
                img[(y - 1) * stride + x - bpp] as i32
            } else {
                0
            };
            let pred = match f {
                0 => 0,
                1 => a,
                2 => b,
                3 => (a + b) / 2,
                4 => {
                    let p = a + b - c;
                    let (pa, pb, pc) = ((p - a).abs(), (p - b).abs(), (p - c).abs());
                    if pa <= pb && pa <= pc {
                        a
                    } else if pb <= pc {
                        b
                    } else {
                        c
                    }
                }
                _ => panic!("filter {f}"),
            };
            img[y * stride + x] = (line[x] as i32 + pred) as u8;
        }
    }
    let px = img
        .chunks(bpp)
        .map(|p| [p[0], p[1], p[2], if bpp == 4 { p[3] } else { 255 }])
        .collect();
    Rgba {
        width: w,
        height: h,
        px,
    }
}
