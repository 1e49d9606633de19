//! The glb container (header, JSON chunk, BIN chunk), base64 data URIs and
//! percent-decoding: the byte-level plumbing under the glTF reader and writers
//! (base64 and percent-decoding from the `base64` and `percent-encoding` crates).

use crate::ImportError;

/// glb magic, `glTF` in ASCII.
pub(crate) const MAGIC: &[u8; 4] = b"glTF";
/// Chunk type of the JSON chunk, `JSON` in ASCII.
pub(crate) const CHUNK_JSON: u32 = 0x4E4F_534A;
/// Chunk type of the binary chunk, `BIN\0` in ASCII.
pub(crate) const CHUNK_BIN: u32 = 0x004E_4942;

/// The two chunks of a glb that matter.
pub(crate) struct GlbChunks<'a> {
    pub json: &'a [u8],
    pub bin: Option<&'a [u8]>,
}

fn u32_at(bytes: &[u8], at: usize) -> Option<u32> {
    let b = bytes.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

/// Splits a glb into its JSON and (first) BIN chunk. Unknown chunk types are
/// skipped, as the spec asks; bytes after the declared length are ignored.
pub(crate) fn split(bytes: &[u8]) -> Result<GlbChunks<'_>, ImportError> {
    if bytes.len() < 12 {
        return Err(ImportError::TruncatedGlb { declared: 12, actual: bytes.len() });
    }
    if &bytes[0..4] != MAGIC {
        return Err(ImportError::InvalidGlb { reason: "no glTF magic".into() });
    }
    let version = u32_at(bytes, 4).unwrap_or(0);
    if version != 2 {
        return Err(ImportError::InvalidGlb { reason: format!("version {version}, expected 2") });
    }
    let declared = u32_at(bytes, 8).unwrap_or(0) as usize;
    if declared > bytes.len() {
        return Err(ImportError::TruncatedGlb { declared: declared as u64, actual: bytes.len() });
    }
    if declared < 12 {
        return Err(ImportError::InvalidGlb {
            reason: format!("header length {declared} is shorter than the header"),
        });
    }
    let data = &bytes[..declared];
    let mut offset = 12;
    let mut chunk = 0;
    let mut json = None;
    let mut bin = None;
    while offset < data.len() {
        let (Some(length), Some(kind)) = (u32_at(data, offset), u32_at(data, offset + 4)) else {
            return Err(ImportError::GlbChunkPastEnd {
                chunk,
                offset,
                length: 8,
                available: data.len() - offset,
            });
        };
        let start = offset + 8;
        let available = data.len() - start;
        if length as usize > available {
            return Err(ImportError::GlbChunkPastEnd { chunk, offset, length: u64::from(length), available });
        }
        let body = &data[start..start + length as usize];
        match (chunk, kind) {
            (0, CHUNK_JSON) => json = Some(body),
            (0, _) => {
                return Err(ImportError::InvalidGlb {
                    reason: format!("first chunk has type {kind:#010x}, expected JSON"),
                })
            }
            (_, CHUNK_BIN) if bin.is_none() => bin = Some(body),
            (_, CHUNK_JSON) => {
                return Err(ImportError::InvalidGlb {
                    reason: format!("chunk {chunk} is a second JSON chunk"),
                })
            }
            _ => {}
        }
        // Chunks start on 4-byte boundaries; a writer that forgot the padding is
        // still read (the next header is looked for right after the body).
        offset = start + length as usize;
        chunk += 1;
    }
    match json {
        Some(json) => Ok(GlbChunks { json, bin }),
        None => Err(ImportError::InvalidGlb { reason: "no JSON chunk".into() }),
    }
}

use base64::engine::{DecodePaddingMode, GeneralPurpose, GeneralPurposeConfig};
use base64::Engine as _;

/// Standard alphabet, padding written, either accepted.
const STANDARD: GeneralPurpose = GeneralPurpose::new(
    &base64::alphabet::STANDARD,
    GeneralPurposeConfig::new().with_decode_padding_mode(DecodePaddingMode::Indifferent),
);
/// URL-safe alphabet, padding optional.
const URL_SAFE: GeneralPurpose = GeneralPurpose::new(
    &base64::alphabet::URL_SAFE,
    GeneralPurposeConfig::new().with_decode_padding_mode(DecodePaddingMode::Indifferent),
);

/// Standard base64 with padding.
pub(crate) fn base64_encode(bytes: &[u8]) -> String {
    STANDARD.encode(bytes)
}

/// Standard or URL-safe base64; padding optional; no whitespace.
pub(crate) fn base64_decode(text: &str) -> Result<Vec<u8>, String> {
    let engine = if text.contains(['-', '_']) { &URL_SAFE } else { &STANDARD };
    engine.decode(text).map_err(|e| e.to_string())
}

/// Decodes `data:[<mediatype>];base64,<data>`. `None` if `uri` is not a data URI.
pub(crate) fn decode_data_uri(uri: &str) -> Option<Result<Vec<u8>, String>> {
    let rest = uri.strip_prefix("data:")?;
    let Some((header, data)) = rest.split_once(',') else {
        return Some(Err("no ',' after the media type".into()));
    };
    if !header.ends_with(";base64") {
        return Some(Err(format!("only base64 data URIs are read, not \"data:{header},\"")));
    }
    Some(base64_decode(data))
}

/// Percent-decodes a glTF buffer URI into a file name (`my%20head.bin` →
/// `my head.bin`), for resolvers that look files up by name; malformed escapes
/// stay literal, invalid UTF-8 is replaced. [`crate::policy::relative_uri_path`]
/// is the checked form resolvers should use.
pub fn percent_decode(uri: &str) -> String {
    percent_encoding::percent_decode_str(uri).decode_utf8_lossy().into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_round_trips_every_length() {
        let data: Vec<u8> = (0..=255u8).collect();
        for n in 0..40 {
            let enc = base64_encode(&data[..n]);
            assert_eq!(enc.len() % 4, 0);
            assert_eq!(base64_decode(&enc).expect("valid"), &data[..n], "length {n}");
        }
        assert_eq!(base64_encode(b"Man"), "TWFu");
        assert_eq!(base64_encode(b"Ma"), "TWE=");
        assert!(base64_decode("TW!u").is_err());
        assert!(base64_decode("T").is_err());
    }

    #[test]
    fn percent_decoding() {
        assert_eq!(percent_decode("my%20head.bin"), "my head.bin");
        assert_eq!(percent_decode("100%"), "100%");
        assert_eq!(percent_decode("%zz"), "%zz");
    }

    #[test]
    fn data_uris() {
        assert_eq!(decode_data_uri("data:application/octet-stream;base64,TWFu"), Some(Ok(b"Man".to_vec())));
        assert!(decode_data_uri("head.bin").is_none());
        assert!(matches!(decode_data_uri("data:text/plain,abc"), Some(Err(_))));
    }
}
