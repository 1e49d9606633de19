//! The share link: a pose in the page URL's fragment, `#p1=` + base64url (no padding) of
//! exact little-endian `f64` offsets, so the pose that comes back is the one sent, bit for bit.
//! Independent of the DOM, tested natively. The format is in `docs/share-link.md`.
//!
//! ```text
//! u32  fingerprint of the rig's handle names (FNV-1a over the names in rig order, each
//!      followed by a newline): a link made on another face is refused, not misapplied
//! then, per handle whose offset is not (+0, +0, +0), in rig order:
//! u16  handle index in the rig (the jaw, when the rig has one, is index `handles.len()`,
//!      its value `(open, yaw, forward)`)
//! u8   which components follow (bit 0 x, bit 1 y, bit 2 z; a component whose bits are 0 is +0)
//! f64  each component named by the mask, x then y then z
//! ```

use base64::engine::{DecodePaddingMode, GeneralPurpose, GeneralPurposeConfig};
use base64::Engine as _;
use fatpad_core::rig::{Pose, Rig};
use glam::DVec3;

/// What the fragment of a share link starts with (version 1).
pub const PREFIX: &str = "p1=";

/// base64url: written without padding, read with or without it.
const URL_SAFE: GeneralPurpose = GeneralPurpose::new(
    &base64::alphabet::URL_SAFE,
    GeneralPurposeConfig::new()
        .with_encode_padding(false)
        .with_decode_padding_mode(DecodePaddingMode::Indifferent),
);

/// Why a fragment is not a pose for this face.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum ShareError {
    /// The fragment does not start with `p1=` (another version, or not a pose link).
    #[error("not a fatpad pose link (it should start with #{PREFIX})")]
    NotALink,
    /// Not base64url.
    #[error("the link is damaged (not base64url: {0})")]
    Base64(String),
    /// Ends in the middle of a record.
    #[error("the link is damaged (cut short at byte {0})")]
    Truncated(usize),
    /// Made for a face with other handles.
    #[error("the link was made on another face (its handles are not this face's)")]
    OtherFace,
    /// A handle index the rig does not have.
    #[error("the link names handle #{index}, this face has {count}")]
    NoHandle {
        /// The index in the link.
        index: usize,
        /// The rig's handle count.
        count: usize,
    },
    /// The same handle twice, or out of rig order.
    #[error("the link lists handle #{0} out of order or twice")]
    Order(usize),
    /// A mask with bits beyond x, y, z, or no bit.
    #[error("the link is damaged (component mask {0:#04x})")]
    Mask(u8),
    /// An offset that is NaN or infinite.
    #[error("the link holds a non-finite offset for handle #{0}")]
    NotFinite(usize),
}

/// FNV-1a (32 bits) of the handle names, each followed by `\n`.
pub fn fingerprint(rig: &Rig) -> u32 {
    let mut hash: u32 = 0x811c_9dc5;
    for handle in &rig.handles {
        for &byte in handle.name.as_bytes().iter().chain(b"\n") {
            hash ^= u32::from(byte);
            hash = hash.wrapping_mul(0x0100_0193);
        }
    }
    hash
}

/// The fragment (without `#`) that carries `pose` on `rig`. Handles the rig does not have
/// cannot be in a document's pose; they are skipped.
pub fn encode(pose: &Pose, rig: &Rig) -> String {
    let mut bytes = fingerprint(rig).to_le_bytes().to_vec();
    for index in 0..rig.grab_count() {
        let Some(offset) = pose.offsets.get(rig.grab_name(index)) else { continue };
        let components = offset.to_array();
        let mask = components
            .iter()
            .enumerate()
            .fold(0u8, |m, (k, c)| if c.to_bits() != 0 { m | (1 << k) } else { m });
        if mask == 0 {
            continue;
        }
        let Ok(index) = u16::try_from(index) else { break };
        bytes.extend_from_slice(&index.to_le_bytes());
        bytes.push(mask);
        for (k, c) in components.iter().enumerate() {
            if mask & (1 << k) != 0 {
                bytes.extend_from_slice(&c.to_le_bytes());
            }
        }
    }
    format!("{PREFIX}{}", URL_SAFE.encode(bytes))
}

/// The pose a fragment (with or without its `#`) carries for `rig`.
pub fn decode(fragment: &str, rig: &Rig) -> Result<Pose, ShareError> {
    let fragment = fragment.strip_prefix('#').unwrap_or(fragment);
    let data = fragment.strip_prefix(PREFIX).ok_or(ShareError::NotALink)?;
    let bytes = URL_SAFE.decode(data).map_err(|e| ShareError::Base64(e.to_string()))?;
    let mut reader = Reader { bytes: &bytes, at: 0 };
    let print = reader.take(4)?;
    if u32::from_le_bytes([print[0], print[1], print[2], print[3]]) != fingerprint(rig) {
        return Err(ShareError::OtherFace);
    }
    let mut pose = Pose::default();
    let mut next = 0usize;
    while reader.at < bytes.len() {
        let raw = reader.take(2)?;
        let index = usize::from(u16::from_le_bytes([raw[0], raw[1]]));
        if index >= rig.grab_count() {
            return Err(ShareError::NoHandle { index, count: rig.grab_count() });
        }
        if index < next {
            return Err(ShareError::Order(index));
        }
        next = index + 1;
        let mask = reader.take(1)?[0];
        if mask == 0 || mask > 0b111 {
            return Err(ShareError::Mask(mask));
        }
        let mut c = [0.0f64; 3];
        for (k, value) in c.iter_mut().enumerate() {
            if mask & (1 << k) != 0 {
                let mut le = [0u8; 8];
                le.copy_from_slice(reader.take(8)?);
                *value = f64::from_le_bytes(le);
            }
        }
        let offset = DVec3::from_array(c);
        if !offset.is_finite() {
            return Err(ShareError::NotFinite(index));
        }
        pose.offsets.insert(rig.grab_name(index).to_owned(), offset);
    }
    Ok(pose)
}

/// Reads the link's bytes front to back.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], ShareError> {
        let part = self.bytes.get(self.at..self.at + n).ok_or(ShareError::Truncated(self.at))?;
        self.at += n;
        Ok(part)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rig() -> Rig {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../public/rig.glb");
        fatpad_gltf::rig::read_rig_glb(&std::fs::read(path).expect("public/rig.glb")).expect("a rig").1
    }

    fn pose(entries: &[(&str, [f64; 3])]) -> Pose {
        Pose { offsets: entries.iter().map(|(n, c)| ((*n).to_owned(), DVec3::from_array(*c))).collect() }
    }

    fn bits(p: &Pose) -> Vec<(String, [u64; 3])> {
        p.offsets.iter().map(|(n, v)| (n.clone(), v.to_array().map(f64::to_bits))).collect()
    }

    #[test]
    fn round_trip_is_bit_exact_and_compact() {
        let rig = rig();
        let p = pose(&[
            ("brow.L.outer", [0.1 + 0.2, -1e-300, 0.0]),
            ("chin.center", [-0.0, 0.003_141_592_653_589_793, f64::MIN_POSITIVE / 3.0]),
            ("brow.R.outer", [0.0, 0.0, 0.0]),
        ]);
        let link = encode(&p, &rig);
        assert!(link.starts_with("p1=") && link.len() < 80, "{link}");
        let back = decode(&format!("#{link}"), &rig).expect("decodes");
        // -0.0 survives; the all-zero handle is at rest either way (absent).
        let mut expected = p.clone();
        expected.offsets.remove("brow.R.outer");
        assert_eq!(bits(&back), bits(&expected));
        assert_eq!(decode(&encode(&Pose::default(), &rig), &rig).expect("rest"), Pose::default());
    }

    #[test]
    fn damaged_or_foreign_links_are_refused_with_a_reason() {
        let rig = rig();
        let link = encode(&pose(&[("brow.L.outer", [0.001, 0.002, 0.003])]), &rig);
        assert_eq!(decode("q=abc", &rig), Err(ShareError::NotALink));
        assert!(matches!(decode("p1=@@@", &rig), Err(ShareError::Base64(_))));
        let mut other = rig.clone();
        other.handles[0].name.push('x');
        assert_eq!(decode(&link, &other), Err(ShareError::OtherFace));
        let forge = |tail: &[u8]| {
            let mut bytes = fingerprint(&rig).to_le_bytes().to_vec();
            bytes.extend_from_slice(tail);
            format!("p1={}", URL_SAFE.encode(bytes))
        };
        assert!(matches!(
            decode(&forge(&[200, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0]), &rig),
            Err(ShareError::NoHandle { .. })
        ));
        assert_eq!(decode(&forge(&[0, 0, 8]), &rig), Err(ShareError::Mask(8)));
        let cut = [[2, 0, 0b101].as_slice(), &1e-3f64.to_le_bytes(), &[0, 0, 0]].concat();
        assert_eq!(decode(&forge(&cut), &rig), Err(ShareError::Truncated(15)));
        let nan = f64::NAN.to_le_bytes();
        assert_eq!(
            decode(&forge(&[[1, 0, 1].as_slice(), &nan].concat()), &rig),
            Err(ShareError::NotFinite(1))
        );
        let one = 1e-3f64.to_le_bytes();
        let twice = [[3, 0, 1].as_slice(), &one, &[3, 0, 1], &one].concat();
        assert_eq!(decode(&forge(&twice), &rig), Err(ShareError::Order(3)));
    }
}
