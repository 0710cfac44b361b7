//! Partial films: the f64 sums of a render of a range of sample indices, lossless, so that
//! renders of disjoint ranges (on other machines) add up to the render of their union.
//!
//! File layout (little-endian):
//!
//! | bytes | what |
//! |---|---|
//! | 16 | magic `NEUMANN PARTIAL\n` |
//! | 4 | format version ([`VERSION`]) |
//! | 4 | header length `h` |
//! | h | the header: JSON ([`Header`]): scene hash, settings, sample range, counts |
//! | 24·n, 24·n, 4·n | per pixel (n = width × height, row-major): sum, sum of squares (RGB f64), sample count (u32) |
//! | 24·n | splat sums (RGB f64), if the header says the film has them (light tracing, BDPT) |
//! | 8 | checksum of everything before it ([`checksum`]) |

use std::path::Path;

use anyhow::{Context, Result, bail};
use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::film::Film;
use crate::integrator::Method;
use crate::render::{Budget, Job};

pub const MAGIC: &[u8; 16] = b"NEUMANN PARTIAL\n";
pub const VERSION: u32 = 1;

/// Everything about a partial film but its sums. Films merge only if their `scene` and
/// `settings` are equal.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// FNV-1a of the scene file's bytes, in hex.
    pub scene: String,
    pub settings: Settings,
    /// Sample indices `range[0] .. range[1]` of every pixel.
    pub range: [u32; 2],
    pub light_paths: u64,
    pub invalid: u64,
    /// Whether splat sums follow the pixel sums.
    pub splats: bool,
}

impl Header {
    /// The header of `film`, rendered by `job` from the scene file of bytes `scene`: the
    /// file's hash, every setting that changes the image, the sample range.
    pub fn of(scene: &[u8], job: &Job, film: &Film) -> Result<Header> {
        let Budget::Spp(spp) = job.budget else {
            bail!("a partial film needs a sample count, not a time budget");
        };
        let range = job.samples()?;
        Ok(Header {
            scene: scene_hash(scene),
            settings: Settings {
                method: job.method.name().into(),
                mis: format!("{:?}", job.mis).to_lowercase(),
                sampler: job.sampler.name().into(),
                filter: job.filter.kind.name().into(),
                filter_radius: job.filter.radius,
                max_depth: job.pt.max_depth,
                nee: job.pt.nee,
                bsdf_sampling: format!("{:?}", job.pt.sampling).to_lowercase(),
                rr_start: job.pt.rr_start,
                width: film.width,
                height: film.height,
                seed: job.seed,
                spp,
            },
            range: [range.start, range.end],
            light_paths: film.light_paths,
            invalid: film.invalid,
            splats: job.method != Method::Pt,
        })
    }
}

/// Every setting that changes the image (the backend and the thread count do not).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    pub method: String,
    pub mis: String,
    pub sampler: String,
    pub filter: String,
    pub filter_radius: f32,
    pub max_depth: u32,
    pub nee: bool,
    pub bsdf_sampling: String,
    pub rr_start: u32,
    pub width: u32,
    pub height: u32,
    pub seed: u64,
    /// Samples per pixel of the whole render (the stratified sampler's strata).
    pub spp: u32,
}

/// A partial film: its header and sums.
#[derive(Clone, Debug)]
pub struct Partial {
    pub header: Header,
    pub film: Film,
}

/// Adds RGB f64 triples, from their little-endian bytes, to `dst`.
fn add_vec3s(bytes: &[u8], dst: &mut [DVec3]) {
    for (p, b) in dst.iter_mut().zip(bytes.chunks_exact(24)) {
        let c = |k: usize| f64::from_le_bytes(b[8 * k..8 * k + 8].try_into().expect("eight"));
        *p += DVec3::new(c(0), c(1), c(2));
    }
}

/// FNV-1a of `bytes`, the scene hash.
pub fn scene_hash(bytes: &[u8]) -> String {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x100_0000_01b3);
    }
    format!("{h:016x}")
}

/// A 64-bit checksum of `bytes`: four interleaved chains over eight-byte words (so that
/// the multiplies overlap), each word xored in and multiplied by an odd constant (a
/// bijection, so a change in any one word always changes its chain), then the chains, the
/// tail and the length mixed together.
pub fn checksum(bytes: &[u8]) -> u64 {
    let mut h = [
        0x9e37_79b9_7f4a_7c15u64,
        0xbf58_476d_1ce4_e5b9,
        0x94d0_49bb_1331_11eb,
        0xd6e8_feb8_6659_fd93,
    ];
    let mut blocks = bytes.chunks_exact(32);
    for b in &mut blocks {
        for (k, h) in h.iter_mut().enumerate() {
            let w = u64::from_le_bytes(b[8 * k..8 * k + 8].try_into().expect("eight bytes"));
            *h = (*h ^ w).wrapping_mul(0xff51_afd7_ed55_8ccd).rotate_left(29);
        }
    }
    let mut t = bytes.len() as u64;
    for (k, &x) in blocks.remainder().iter().enumerate() {
        t = (t ^ ((x as u64) << (8 * (k % 8)))).wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    }
    let mix = crate::lanes::rng::mix;
    h.iter().fold(mix(t), |acc, &x| mix(acc ^ x))
}

impl Partial {
    /// The file's bytes.
    pub fn encode(&self) -> Vec<u8> {
        Self::encode_parts(&self.header, &self.film)
    }

    /// The bytes of the partial film of `header` and `film`, without taking the film.
    pub fn encode_parts(h: &Header, f: &Film) -> Vec<u8> {
        let header = serde_json::to_vec(h).expect("a header serialises");
        let n = f.count.len();
        let mut out =
            Vec::with_capacity(24 + header.len() + n * if h.splats { 76 } else { 52 } + 8);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&(header.len() as u32).to_le_bytes());
        out.extend_from_slice(&header);
        let put = |out: &mut Vec<u8>, v: &[DVec3]| {
            for p in v {
                for c in p.to_array() {
                    out.extend_from_slice(&c.to_le_bytes());
                }
            }
        };
        put(&mut out, &f.sum);
        put(&mut out, &f.sum2);
        for c in &f.count {
            out.extend_from_slice(&c.to_le_bytes());
        }
        if h.splats {
            put(&mut out, &f.splat);
        }
        let sum = checksum(&out);
        out.extend_from_slice(&sum.to_le_bytes());
        out
    }

    /// A partial film from the bytes of a file, checked ([`Partial::check`]).
    pub fn decode(bytes: &[u8], what: &str) -> Result<Partial> {
        let header = Self::check(bytes, what)?;
        let mut film = Film::new(header.settings.width, header.settings.height);
        Self::add_to(bytes, &header, &mut film);
        Ok(Partial { header, film })
    }

    /// The header of a file's bytes, checked: magic, version, header, size and checksum.
    /// `what` names the file in errors.
    pub fn check(bytes: &[u8], what: &str) -> Result<Header> {
        let header = Self::header_of(bytes, what)?;
        let want = Self::check_len(bytes, &header, bytes.len() as u64, what)?;
        let stored = u64::from_le_bytes(bytes[want - 8..].try_into().expect("eight bytes"));
        if checksum(&bytes[..want - 8]) != stored {
            bail!("{what}: checksum mismatch: the file is corrupted");
        }
        Ok(header)
    }

    /// The file size the header (read from `head`, the file's first bytes) implies, checked
    /// against the file's length `len`.
    pub fn check_len(head: &[u8], header: &Header, len: u64, what: &str) -> Result<usize> {
        let want = Self::size(head, header)
            .with_context(|| format!("{what}: the header's image size overflows"))?;
        if len != want as u64 {
            bail!(
                "{what}: {len} bytes where a {}×{} partial film has {want}: truncated or padded",
                header.settings.width,
                header.settings.height
            );
        }
        Ok(want)
    }

    /// The file size the header implies.
    fn size(bytes: &[u8], header: &Header) -> Option<usize> {
        let h_len = u32::from_le_bytes(bytes[20..24].try_into().ok()?) as usize;
        let n = header.settings.width as usize * header.settings.height as usize;
        let per_pixel = if header.splats { 76 } else { 52 };
        n.checked_mul(per_pixel)?.checked_add(24 + h_len + 8)
    }

    /// Adds the sums of a checked file's bytes to `film` (of the header's size): pixel sums,
    /// squares, counts, splats, light subpaths and invalid samples.
    pub fn add_to(bytes: &[u8], header: &Header, film: &mut Film) {
        let h_len = u32::from_le_bytes(bytes[20..24].try_into().expect("four bytes")) as usize;
        let (data, n) = (24 + h_len, film.count.len());
        let block = |k: usize, size: usize| &bytes[data + k * n..][..size * n];
        add_vec3s(block(0, 24), &mut film.sum);
        add_vec3s(block(24, 24), &mut film.sum2);
        for (c, b) in film.count.iter_mut().zip(block(48, 4).chunks_exact(4)) {
            *c += u32::from_le_bytes(b.try_into().expect("four bytes"));
        }
        if header.splats {
            add_vec3s(block(52, 24), &mut film.splat);
        }
        film.light_paths += header.light_paths;
        film.invalid += header.invalid;
    }

    /// The header of a partial film's bytes (checking the magic and version only).
    pub fn header_of(bytes: &[u8], what: &str) -> Result<Header> {
        if bytes.len() < 24 || &bytes[..16] != MAGIC {
            bail!("{what}: not a neumann partial film");
        }
        let version = u32::from_le_bytes(bytes[16..20].try_into().expect("four bytes"));
        if version != VERSION {
            bail!("{what}: partial film version {version}; this build reads version {VERSION}");
        }
        let h_len = u32::from_le_bytes(bytes[20..24].try_into().expect("four bytes")) as usize;
        let text = bytes
            .get(24..24 + h_len)
            .with_context(|| format!("{what}: truncated in its header"))?;
        let header: Header = serde_json::from_slice(text)
            .with_context(|| format!("{what}: the header is not valid"))?;
        let s = &header.settings;
        let pixels = s.width as u64 * s.height as u64;
        if s.width == 0 || s.height == 0 || pixels > crate::scene::limits::MAX_PIXELS {
            bail!(
                "{what}: the header's image size {}×{} is out of range",
                s.width,
                s.height
            );
        }
        if header.range[0] >= header.range[1] || header.range[1] > s.spp {
            bail!(
                "{what}: the sample range {}..{} is not within 0..{}",
                header.range[0],
                header.range[1],
                s.spp
            );
        }
        Ok(header)
    }

    /// Reads and checks the partial film at `path`.
    pub fn read(path: &Path) -> Result<Partial> {
        let bytes =
            std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
        Partial::decode(&bytes, &path.display().to_string())
    }

    /// Whether `bytes` start as a partial film does.
    pub fn is_partial(bytes: &[u8]) -> bool {
        bytes.starts_with(MAGIC)
    }
}
