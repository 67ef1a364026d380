//! KTX 2.0 containers (Khronos KTX 2.0 specification): the writer of
//! `--format ktx2*` bundles and the bounded reader [`read_bundle`](crate::read_bundle) uses.
//!
//! mapgen writes one 2D texture per map, every level of its mip chain, always
//! four channels (RGBA; a zone map with fewer δ channels has its unused
//! channels stored as 0; the one-channel `maxmip` and `cone` maps hold their
//! value in R, and each is one level: the stacked pyramid image, the cone
//! map), in the vkFormat of the map's encoding:
//!
//! | encoding | vkFormat | typeSize | texel bytes |
//! |---|---|---|---|
//! | `unorm8`  | `VK_FORMAT_R8G8B8A8_UNORM` (37) | 1 | 4 |
//! | `unorm16` | `VK_FORMAT_R16G16B16A16_UNORM` (91) | 2 | 8 |
//! | `f16`     | `VK_FORMAT_R16G16B16A16_SFLOAT` (97) | 2 | 8 |
//! | `f32`     | `VK_FORMAT_R32G32B32A32_SFLOAT` (109) | 4 | 16 |
//!
//! File layout, in order: the 12-byte identifier, the header (vkFormat,
//! typeSize, pixelWidth, pixelHeight, pixelDepth 0, layerCount 0, faceCount 1,
//! levelCount, supercompressionScheme 0 or 2 = Zstandard), the section index
//! (DFD, KVD, no SGD), the level index (level 0 first), the DFD, the KVD, then
//! the level data **from the smallest level to the largest** (the spec's order,
//! so a streaming reader gets a low-resolution image first). Uncompressed levels
//! start at multiples of `lcm(texel bytes, 4)` (zero padding); supercompressed
//! ones are not aligned (alignment 1, as the spec requires).
//!
//! DFD: one Basic Data Format Descriptor block (version 2, KDF 1.3), colour
//! model RGBSDA, primaries BT.709, transfer **linear** (heights, zones and
//! biased normals are data, not sRGB colour), straight alpha, a 1×1×1×1 texel
//! block, `bytesPlane0` = texel bytes, and one sample per channel R, G, B, A
//! (channel ids 0, 1, 2, 15) with its bit offset and length; unorm samples span
//! `[0, 2^bits − 1]`, float samples carry the FLOAT and SIGNED qualifiers and
//! span the f32 bit patterns of −1.0 and 1.0.
//!
//! KVD: `KTXwriter` = `mapgen VERSION`, and with supercompression
//! `KTXwriterScParams` naming the encoder. Zstandard output comes from ruzstd's
//! `Fastest` level (about zstd level 1), a single-threaded encoder: the same
//! bytes for the same samples whatever the thread count.
//!
//! The reader refuses anything else (another vkFormat, a different DFD, layers,
//! faces, depth, other supercompression) with one line naming the file, and
//! checks every size from the header against the limits before allocating.

use std::io::{Read, Seek, SeekFrom, Write};
use std::path::Path;

use half::f16;
use sha2::{Digest, Sha256};

use crate::error::{MapgenError, Result};
use crate::mips::{mip_levels, mip_size};
use crate::quantize::{Encoding, Samples};

/// The KTX 2.0 file identifier `«KTX 20»\r\n\x1A\n`.
pub const IDENTIFIER: [u8; 12] = [
    0xAB, 0x4B, 0x54, 0x58, 0x20, 0x32, 0x30, 0xBB, 0x0D, 0x0A, 0x1A, 0x0A,
];

/// `supercompressionScheme` of Zstandard.
pub const SCHEME_ZSTD: u32 = 2;

const HEADER_LEN: usize = 80;
const LEVEL_INDEX_LEN: usize = 24;

/// The vkFormat mapgen stores `encoding` in (always four channels).
pub fn vk_format(encoding: Encoding) -> u32 {
    match encoding {
        Encoding::Unorm8 => 37,
        Encoding::Unorm16 => 91,
        Encoding::F16 => 97,
        Encoding::F32 => 109,
    }
}

fn encoding_of(vk: u32) -> Option<Encoding> {
    [
        Encoding::Unorm8,
        Encoding::Unorm16,
        Encoding::F16,
        Encoding::F32,
    ]
    .into_iter()
    .find(|&e| vk_format(e) == vk)
}

/// Bytes of one channel of `encoding` (the header's `typeSize`).
pub fn type_size(encoding: Encoding) -> u32 {
    match encoding {
        Encoding::Unorm8 => 1,
        Encoding::Unorm16 | Encoding::F16 => 2,
        Encoding::F32 => 4,
    }
}

fn texel_bytes(encoding: Encoding) -> u64 {
    4 * type_size(encoding) as u64
}

/// The Basic Data Format Descriptor of `encoding`'s vkFormat, with the leading
/// `dfdTotalSize` word: the DFD section exactly as written.
pub fn dfd(encoding: Encoding) -> Vec<u8> {
    let bits = 8 * type_size(encoding);
    let float = matches!(encoding, Encoding::F16 | Encoding::F32);
    let block_size: u32 = 24 + 16 * 4;
    let mut v = Vec::with_capacity(4 + block_size as usize);
    let mut word = |w: u32| v.extend_from_slice(&w.to_le_bytes());
    word(4 + block_size); // dfdTotalSize
    word(0); // vendorId KHRONOS (17 bits) | descriptorType BASIC (15 bits)
    word(2 | (block_size << 16)); // versionNumber 2 (KDF 1.3) | descriptorBlockSize
                                  // colorModel RGBSDA 1, colorPrimaries BT709 1, transferFunction LINEAR 1, flags 0
    word(1 | (1 << 8) | (1 << 16));
    word(0); // texelBlockDimension0..3 = 1×1×1×1 (stored minus one)
    word(texel_bytes(encoding) as u32); // bytesPlane0 = texel bytes, bytesPlane1..3 = 0
    word(0); // bytesPlane4..7
    for (c, id) in [0u32, 1, 2, 15].into_iter().enumerate() {
        let qualifiers = if float { 0x80 | 0x40 } else { 0 }; // FLOAT | SIGNED
        word((c as u32 * bits) | ((bits - 1) << 16) | ((id | qualifiers) << 24));
        word(0); // samplePosition0..3
        let (lower, upper) = if float {
            ((-1.0f32).to_bits(), 1.0f32.to_bits())
        } else {
            (0, (1u32 << bits) - 1)
        };
        word(lower);
        word(upper);
    }
    v
}

/// The key/value data section: `KTXwriter`, and `KTXwriterScParams` when
/// supercompressed, sorted by key, each entry padded to 4 bytes.
fn kvd(zstd: bool) -> Vec<u8> {
    let writer = format!("mapgen {}", env!("CARGO_PKG_VERSION"));
    let mut pairs = vec![("KTXwriter", writer)];
    if zstd {
        pairs.push((
            "KTXwriterScParams",
            "--zstd 1 (ruzstd 0.9 Fastest)".to_string(),
        ));
    }
    let mut v = Vec::new();
    for (key, value) in pairs {
        let mut kv = key.as_bytes().to_vec();
        kv.push(0);
        kv.extend_from_slice(value.as_bytes());
        kv.push(0);
        v.extend_from_slice(&(kv.len() as u32).to_le_bytes());
        v.extend_from_slice(&kv);
        while v.len() % 4 != 0 {
            v.push(0);
        }
    }
    v
}

/// Little-endian bytes of RGBA `samples` (`channels` per texel, padded to 4 with 0).
fn level_bytes(samples: &Samples, channels: usize) -> Vec<u8> {
    fn pad<T: Copy, const N: usize>(
        v: &[T],
        channels: usize,
        zero: T,
        le: impl Fn(T) -> [u8; N],
    ) -> Vec<u8> {
        let texels = v.len() / channels;
        let mut out = Vec::with_capacity(texels * 4 * N);
        for t in v.chunks_exact(channels) {
            for c in 0..4 {
                out.extend_from_slice(&le(t.get(c).copied().unwrap_or(zero)));
            }
        }
        out
    }
    match samples {
        Samples::U8(v) => pad(v, channels, 0u8, |x| [x]),
        Samples::U16(v) => pad(v, channels, 0u16, u16::to_le_bytes),
        Samples::F16(v) => pad(v, channels, f16::ZERO, |x| x.to_bits().to_le_bytes()),
        Samples::F32(v) => pad(v, channels, 0f32, f32::to_le_bytes),
    }
}

/// One level of a texture to write: `width × height` texels of `channels`
/// (1 to 4) interleaved samples.
#[derive(Debug, Clone, Copy)]
pub struct LevelRef<'a> {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Channels per texel, 1 to 4 (padded to RGBA with 0).
    pub channels: usize,
    /// `width · height · channels` samples, level 0's encoding.
    pub samples: &'a Samples,
}

/// Where one level's data lies in a KTX2 file, as stored (compressed when
/// supercompressed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LevelSpan {
    /// Byte offset from the start of the file.
    pub offset: u64,
    /// Stored byte length.
    pub length: u64,
    /// Length after decompression (texels · texel bytes).
    pub uncompressed: u64,
}

/// Little-endian RGBA bytes of a level, produced a block of texels at a time
/// (the zstd encoder reads them; the plain writer copies them), so no level
/// is ever held twice in memory.
struct LevelReader<'a> {
    level: LevelRef<'a>,
    /// Next texel to convert.
    next: usize,
    buf: Vec<u8>,
    pos: usize,
}

impl<'a> LevelReader<'a> {
    fn new(level: LevelRef<'a>) -> Self {
        LevelReader {
            level,
            next: 0,
            buf: Vec::new(),
            pos: 0,
        }
    }
}

impl Read for LevelReader<'_> {
    fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
        if self.pos == self.buf.len() {
            let texels = self.level.width * self.level.height;
            if self.next == texels {
                return Ok(0);
            }
            let end = (self.next + 4096).min(texels);
            let c = self.level.channels;
            let range = self.next * c..end * c;
            self.buf = match self.level.samples {
                Samples::U8(v) => level_bytes(&Samples::U8(v[range].to_vec()), c),
                Samples::U16(v) => level_bytes(&Samples::U16(v[range].to_vec()), c),
                Samples::F16(v) => level_bytes(&Samples::F16(v[range].to_vec()), c),
                Samples::F32(v) => level_bytes(&Samples::F32(v[range].to_vec()), c),
            };
            self.pos = 0;
            self.next = end;
        }
        let n = out.len().min(self.buf.len() - self.pos);
        out[..n].copy_from_slice(&self.buf[self.pos..self.pos + n]);
        self.pos += n;
        Ok(n)
    }
}

/// Counts and hashes what passes through to the file. A write error is kept,
/// not returned: ruzstd's encoder unwraps its writes (a full disk would be a
/// panic), so the error is reported after the level instead.
struct Tap<'a, W: Write> {
    out: &'a mut W,
    n: u64,
    sha: Sha256,
    err: Option<std::io::Error>,
}

impl<W: Write> Write for Tap<'_, W> {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        if self.err.is_none() {
            match self.out.write_all(b) {
                Ok(()) => {
                    self.sha.update(b);
                    self.n += b.len() as u64;
                }
                Err(e) => self.err = Some(e),
            }
        }
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

/// Writes a KTX2 file holding `levels` (level 0 first, each the
/// [`mip_size`] of level 0, all in one encoding) to `out`,
/// Zstandard-supercompressed when `zstd`, converting (and compressing) one
/// block of texels at a time; then seeks back to fill in the level index.
/// Returns each level's [`LevelSpan`] and the SHA-256 (lowercase hex) of its
/// stored bytes. Panics on inconsistent levels (a programming error: the
/// bundle writer makes them).
pub fn write_ktx2<W: Write + Seek>(
    out: &mut W,
    levels: &[LevelRef<'_>],
    zstd: bool,
) -> std::io::Result<Vec<(LevelSpan, String)>> {
    assert!(!levels.is_empty(), "at least one level");
    let enc = levels[0].samples.encoding();
    let (w, h) = (levels[0].width, levels[0].height);
    for (k, l) in levels.iter().enumerate() {
        assert_eq!(
            (l.width, l.height),
            mip_size(w, h, k as u32),
            "level {k} size"
        );
        assert_eq!(l.samples.encoding(), enc, "one encoding for every level");
        assert!((1..=4).contains(&l.channels));
        assert_eq!(l.samples.len(), l.width * l.height * l.channels);
    }
    let n = levels.len();
    let dfd = dfd(enc);
    let kvd = kvd(zstd);
    let dfd_off = HEADER_LEN + LEVEL_INDEX_LEN * n;
    let kvd_off = dfd_off + dfd.len();
    let mut head = Vec::with_capacity(kvd_off + kvd.len());
    head.extend_from_slice(&IDENTIFIER);
    for x in [
        vk_format(enc),
        type_size(enc),
        w as u32,
        h as u32,
        0, // pixelDepth
        0, // layerCount
        1, // faceCount
        n as u32,
        if zstd { SCHEME_ZSTD } else { 0 },
        dfd_off as u32,
        dfd.len() as u32,
        kvd_off as u32,
        kvd.len() as u32,
    ] {
        head.extend_from_slice(&x.to_le_bytes());
    }
    head.extend_from_slice(&0u64.to_le_bytes()); // sgdByteOffset
    head.extend_from_slice(&0u64.to_le_bytes()); // sgdByteLength
    head.resize(dfd_off, 0); // the level index, filled in at the end
    head.extend_from_slice(&dfd);
    head.extend_from_slice(&kvd);
    out.write_all(&head)?;
    let mut pos = head.len() as u64;
    let align = if zstd { 1 } else { texel_bytes(enc) }; // lcm(texel bytes, 4)
    let mut result = vec![
        (
            LevelSpan {
                offset: 0,
                length: 0,
                uncompressed: 0,
            },
            String::new(),
        );
        n
    ];
    for k in (0..n).rev() {
        let pad = pos.div_ceil(align) * align - pos;
        out.write_all(&vec![0u8; pad as usize])?;
        pos += pad;
        let l = levels[k];
        let uncompressed = (l.width * l.height) as u64 * texel_bytes(enc);
        let mut tap = Tap {
            out: &mut *out,
            n: 0,
            sha: Sha256::new(),
            err: None,
        };
        if zstd {
            ruzstd::encoding::compress(
                LevelReader::new(l),
                &mut tap,
                ruzstd::encoding::CompressionLevel::Fastest,
            );
        } else {
            std::io::copy(&mut LevelReader::new(l), &mut tap)?;
        }
        if let Some(e) = tap.err.take() {
            return Err(e);
        }
        let length = tap.n;
        let sha = crate::decode::hex(&tap.sha.finalize());
        result[k] = (
            LevelSpan {
                offset: pos,
                length,
                uncompressed,
            },
            sha,
        );
        pos += length;
    }
    out.seek(SeekFrom::Start(HEADER_LEN as u64))?;
    let mut index = Vec::with_capacity(LEVEL_INDEX_LEN * n);
    for (s, _) in &result {
        for x in [s.offset, s.length, s.uncompressed] {
            index.extend_from_slice(&x.to_le_bytes());
        }
    }
    out.write_all(&index)?;
    out.seek(SeekFrom::Start(pos))?;
    Ok(result)
}

/// [`write_ktx2`] into memory: the file's bytes and each level's span.
pub fn encode_ktx2(levels: &[LevelRef<'_>], zstd: bool) -> (Vec<u8>, Vec<LevelSpan>) {
    let mut cur = std::io::Cursor::new(Vec::new());
    let spans = write_ktx2(&mut cur, levels, zstd).expect("writing to memory cannot fail");
    (
        cur.into_inner(),
        spans.into_iter().map(|(s, _)| s).collect(),
    )
}

/// A KTX2 file read back: level 0's size, the encoding and every level's
/// samples (RGBA, four per texel, level 0 first).
#[derive(Debug, Clone, PartialEq)]
pub struct Ktx2Image {
    /// Level 0 columns.
    pub width: usize,
    /// Level 0 rows.
    pub height: usize,
    /// Sample encoding (from the vkFormat).
    pub encoding: Encoding,
    /// Whether the levels were Zstandard-supercompressed.
    pub zstd: bool,
    /// Where each level lies in the file.
    pub spans: Vec<LevelSpan>,
    /// Each level's `4 · width_k · height_k` samples.
    pub levels: Vec<Samples>,
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"))
}

/// Parses and decodes a KTX2 file of the shape mapgen writes (module docs),
/// refusing level 0 above `max_pixels` texels and more than `max_bytes` of
/// decoded samples in all (both checked from the header, before allocating).
/// Every error is one line naming `path`.
pub fn read_ktx2(path: &Path, bytes: &[u8], max_pixels: u64, max_bytes: u64) -> Result<Ktx2Image> {
    let bad = |why: String| MapgenError::bad_data(path, format!("invalid KTX2: {why}"));
    if bytes.len() < HEADER_LEN || bytes[..12] != IDENTIFIER {
        return Err(MapgenError::bad_data(
            path,
            "not a KTX2 file (no KTX 2.0 identifier)",
        ));
    }
    let f = |i: usize| u32_at(bytes, 12 + 4 * i);
    let (vk, ts, w, h, depth, layers, faces, n, scheme) =
        (f(0), f(1), f(2), f(3), f(4), f(5), f(6), f(7), f(8));
    let enc = encoding_of(vk).ok_or_else(|| {
        bad(format!(
            "vkFormat {vk} is not one mapgen writes (37, 91, 97 or 109: RGBA unorm8, unorm16, f16, f32)"
        ))
    })?;
    if ts != type_size(enc) {
        return Err(bad(format!(
            "typeSize {ts}, vkFormat {vk} needs {}",
            type_size(enc)
        )));
    }
    if w == 0 || h == 0 {
        return Err(bad(format!(
            "size {w}x{h}: mapgen maps are 2D, at least 1x1"
        )));
    }
    if depth != 0 || layers != 0 || faces != 1 {
        return Err(bad(format!(
            "pixelDepth {depth}, layerCount {layers}, faceCount {faces}: expected one 2D texture (0, 0, 1)"
        )));
    }
    let pixels = w as u64 * h as u64;
    if pixels > max_pixels {
        return Err(MapgenError::limits(
            path,
            format!("{w}x{h} = {pixels} pixels exceeds the limit of {max_pixels}"),
        ));
    }
    let (w, h) = (w as usize, h as usize);
    let chain = mip_levels(w, h);
    if n == 0 || n > chain {
        return Err(bad(format!(
            "levelCount {n}; a {w}x{h} texture has 1 to {chain} levels"
        )));
    }
    let zstd = match scheme {
        0 => false,
        SCHEME_ZSTD => true,
        s => {
            return Err(bad(format!(
                "supercompressionScheme {s} (mapgen reads none (0) or Zstandard (2))"
            )))
        }
    };
    let n = n as usize;
    let index_end = HEADER_LEN + LEVEL_INDEX_LEN * n;
    if bytes.len() < index_end {
        return Err(bad("file ends inside the level index".into()));
    }
    let (dfd_off, dfd_len) = (u32_at(bytes, 48) as usize, u32_at(bytes, 52) as usize);
    let (kvd_off, kvd_len) = (u32_at(bytes, 56) as u64, u32_at(bytes, 60) as u64);
    let sgd_len = u64_at(bytes, 72);
    let want_dfd = dfd(enc);
    let got_dfd = dfd_off
        .checked_add(dfd_len)
        .and_then(|end| bytes.get(dfd_off..end));
    if got_dfd != Some(want_dfd.as_slice()) {
        return Err(bad(format!(
            "data format descriptor is not the linear RGBA descriptor of vkFormat {vk}"
        )));
    }
    if kvd_off + kvd_len > bytes.len() as u64 {
        return Err(bad("key/value data runs past the end of the file".into()));
    }
    if sgd_len != 0 {
        return Err(bad(format!(
            "supercompression global data of {sgd_len} bytes (mapgen writes none)"
        )));
    }
    // Every size is known from the header: check the total before allocating.
    let mut total = 0u64;
    let mut spans = Vec::with_capacity(n);
    for k in 0..n {
        let at = HEADER_LEN + LEVEL_INDEX_LEN * k;
        let span = LevelSpan {
            offset: u64_at(bytes, at),
            length: u64_at(bytes, at + 8),
            uncompressed: u64_at(bytes, at + 16),
        };
        let (lw, lh) = mip_size(w, h, k as u32);
        let want = lw as u64 * lh as u64 * texel_bytes(enc);
        if span.uncompressed != want {
            return Err(bad(format!(
                "level {k} ({lw}x{lh}) uncompressedByteLength {}, expected {want}",
                span.uncompressed
            )));
        }
        if !zstd && span.length != want {
            return Err(bad(format!(
                "level {k} byteLength {}, expected {want}",
                span.length
            )));
        }
        match span.offset.checked_add(span.length) {
            Some(end) if end <= bytes.len() as u64 && span.offset >= index_end as u64 => {}
            _ => {
                return Err(bad(format!(
                    "level {k} data (offset {}, {} bytes) lies outside the file",
                    span.offset, span.length
                )))
            }
        }
        total = total.saturating_add(want);
        spans.push(span);
    }
    // The spec's order, which the writer follows: the smallest level first,
    // each level's data after the DFD and KVD and after the next smaller
    // level's, never overlapping another (a level's bytes belong to it alone).
    let mut end = (dfd_off + dfd_len).max((kvd_off + kvd_len) as usize) as u64;
    for k in (0..n).rev() {
        let s = &spans[k];
        if s.offset < end {
            return Err(bad(format!(
                "level {k} data (offset {}, {} bytes) overlaps or precedes {} (ending at byte {end}); levels must be stored in order, smallest first, without overlap",
                s.offset,
                s.length,
                if k + 1 < n {
                    format!("level {}", k + 1)
                } else {
                    "the descriptor and key/value data".to_string()
                }
            )));
        }
        end = s.offset + s.length;
    }
    if total > max_bytes {
        return Err(MapgenError::limits(
            path,
            format!("{total} bytes of decoded levels exceeds the limit of {max_bytes} bytes"),
        ));
    }
    let mut levels = Vec::with_capacity(n);
    for (k, s) in spans.iter().enumerate() {
        let stored = &bytes[s.offset as usize..(s.offset + s.length) as usize];
        let owned;
        let raw: &[u8] = if zstd {
            match zstd_content_size(stored) {
                Err(why) => return Err(bad(format!("level {k}: {why}"))),
                Ok(Some(fcs)) if fcs != s.uncompressed => {
                    return Err(bad(format!(
                        "level {k}: its Zstandard frame declares {fcs} bytes, the level holds {}",
                        s.uncompressed
                    )))
                }
                Ok(_) => {}
            }
            // ruzstd's messages are Rust debug structures, some over several
            // lines: say what failed and where instead.
            let dec = ruzstd::decoding::StreamingDecoder::new(stored)
                .map_err(|_| bad(format!("level {k}: invalid Zstandard frame header")))?;
            let mut v = Vec::with_capacity(s.uncompressed as usize);
            if dec.take(s.uncompressed + 1).read_to_end(&mut v).is_err() {
                return Err(bad(format!(
                    "level {k}: corrupt Zstandard data (decoding failed after {} of {} bytes)",
                    v.len(),
                    s.uncompressed
                )));
            }
            if v.len() as u64 != s.uncompressed {
                return Err(bad(format!(
                    "level {k} decompresses to {} bytes, expected {}",
                    v.len(),
                    s.uncompressed
                )));
            }
            owned = v;
            &owned
        } else {
            stored
        };
        levels.push(match enc {
            Encoding::Unorm8 => Samples::U8(raw.to_vec()),
            Encoding::Unorm16 => Samples::U16(
                raw.chunks_exact(2)
                    .map(|b| u16::from_le_bytes([b[0], b[1]]))
                    .collect(),
            ),
            Encoding::F16 => Samples::F16(
                raw.chunks_exact(2)
                    .map(|b| f16::from_bits(u16::from_le_bytes([b[0], b[1]])))
                    .collect(),
            ),
            Encoding::F32 => Samples::F32(
                raw.chunks_exact(4)
                    .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                    .collect(),
            ),
        });
    }
    Ok(Ktx2Image {
        width: w,
        height: h,
        encoding: enc,
        zstd,
        spans,
        levels,
    })
}

/// The `Frame_Content_Size` a Zstandard frame header declares (`None` when
/// the header omits it, as ruzstd's encoder does), or why `b` does not start
/// with a frame header (RFC 8878 §3.1.1).
fn zstd_content_size(b: &[u8]) -> std::result::Result<Option<u64>, String> {
    if b.len() < 5 || b[..4] != [0x28, 0xB5, 0x2F, 0xFD] {
        return Err("not a Zstandard frame (no magic number)".into());
    }
    let fhd = b[4];
    let single = fhd & 0x20 != 0;
    let dict = [0usize, 1, 2, 4][(fhd & 3) as usize];
    let fcs_len = match fhd >> 6 {
        0 if single => 1,
        0 => 0,
        1 => 2,
        2 => 4,
        _ => 8,
    };
    let at = 5 + usize::from(!single) + dict;
    let Some(f) = b.get(at..at + fcs_len) else {
        return Err("Zstandard frame header is truncated".into());
    };
    if fcs_len == 0 {
        return Ok(None);
    }
    let mut v = [0u8; 8];
    v[..fcs_len].copy_from_slice(f);
    let n = u64::from_le_bytes(v);
    Ok(Some(if fcs_len == 2 { n + 256 } else { n }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn write_then_read_every_encoding_with_and_without_zstd() {
        for samples in [
            Samples::U8((0..5 * 3 * 2).map(|k| k as u8 * 7).collect()),
            Samples::U16((0..5 * 3 * 2).map(|k| k as u16 * 2001).collect()),
            Samples::F16(
                (0..5 * 3 * 2)
                    .map(|k| f16::from_f32(k as f32 / 30.0))
                    .collect(),
            ),
            Samples::F32((0..5 * 3 * 2).map(|k| k as f32 / 29.0).collect()),
        ] {
            let l1 = Samples::zeros(samples.encoding(), 2 * 2);
            let levels = [
                LevelRef {
                    width: 5,
                    height: 3,
                    channels: 2,
                    samples: &samples,
                },
                LevelRef {
                    width: 2,
                    height: 1,
                    channels: 2,
                    samples: &l1,
                },
            ];
            for zstd in [false, true] {
                let (bytes, spans) = encode_ktx2(&levels, zstd);
                let p = Path::new("t.ktx2");
                let img = read_ktx2(p, &bytes, 15, 1 << 20).unwrap();
                assert_eq!(img.spans, spans);
                assert_eq!(img.levels.len(), 2);
                let back = img.levels[0].decode_all();
                let want = samples.decode_all();
                for t in 0..15 {
                    assert_eq!(&back[t * 4..t * 4 + 2], &want[t * 2..t * 2 + 2]);
                    assert_eq!(&back[t * 4 + 2..t * 4 + 4], &[0.0, 0.0]);
                }
                // Limits are checked from the header.
                let e = read_ktx2(p, &bytes, 14, 1 << 20).unwrap_err();
                assert_eq!(e.category(), "limits", "{e}");
                let total: u64 = spans.iter().map(|s| s.uncompressed).sum();
                read_ktx2(p, &bytes, 15, total).unwrap();
                let e = read_ktx2(p, &bytes, 15, total - 1).unwrap_err();
                assert_eq!(e.category(), "limits", "{e}");
                // Smallest level first in the file.
                assert!(spans[1].offset < spans[0].offset);
            }
        }
    }

    /// A writer that fails after `left` bytes (a full disk).
    struct Full {
        left: usize,
        pos: u64,
    }

    impl Write for Full {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            if self.left == 0 {
                return Err(std::io::Error::other("disk full"));
            }
            let n = b.len().min(self.left);
            self.left -= n;
            self.pos += n as u64;
            Ok(n)
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    impl Seek for Full {
        fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
            if let SeekFrom::Start(p) = to {
                self.pos = p;
            }
            Ok(self.pos)
        }
    }

    /// A write error inside the Zstandard encoder (which unwraps its writes)
    /// comes back as an error, not a panic, at every point of the file.
    #[test]
    fn write_errors_are_returned_not_panics() {
        let s = Samples::U16((0..64 * 64 * 4).map(|k| (k * 37) as u16).collect());
        let l = LevelRef {
            width: 64,
            height: 64,
            channels: 4,
            samples: &s,
        };
        for zstd in [false, true] {
            let full = encode_ktx2(&[l], zstd).0.len();
            for left in [0, 10, 200, full / 2, full - 1] {
                let mut w = Full { left, pos: 0 };
                let e = write_ktx2(&mut w, &[l], zstd).unwrap_err();
                assert_eq!(e.to_string(), "disk full");
            }
        }
    }
}
