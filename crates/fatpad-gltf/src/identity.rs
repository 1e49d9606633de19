//! The identity of a rig's face: what a pose library ([`crate::library`]) and a rig
//! file's fingerprint (`docs/rig-format.md`) compare to tell one face from another.

use fatpad_core::rig::{HandleCoordinates, Pad, Rig};
use fatpad_core::DVec3;
use serde_json::{json, Value};

/// FNV-1a, 64 bits: a small, stable, platform-independent hash (not cryptographic:
/// it detects a renumbered or edited face, it does not authenticate one).
#[derive(Clone, Copy)]
struct Fnv1a(u64);

impl Fnv1a {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }

    fn bytes(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

/// The fingerprint of a face: FNV-1a 64 over the vertex and triangle counts (u64
/// little-endian), each rest position's f32 bits (x, y, z, little-endian) and each
/// triangle's three u32 indices (little-endian), written `fnv1a64:` and 16 lower-case
/// hex digits. Positions are hashed as f32 because rig files store f32: a rig read
/// back from its file has the fingerprint of the rig that was written.
pub fn face_fingerprint(rest: &[DVec3], triangles: &[[u32; 3]]) -> String {
    let mut h = Fnv1a::new();
    h.bytes(&(rest.len() as u64).to_le_bytes());
    h.bytes(&(triangles.len() as u64).to_le_bytes());
    for p in rest {
        for x in [p.x, p.y, p.z] {
            h.bytes(&(x as f32).to_bits().to_le_bytes());
        }
    }
    for t in triangles {
        for i in t {
            h.bytes(&i.to_le_bytes());
        }
    }
    format!("fnv1a64:{:016x}", h.0)
}

/// The fingerprint of a rig's accessor data (`extras.fatpad.fingerprint.data`):
/// FNV-1a 64 over, in order, each pad's vertices and movable border (vertex u32,
/// m as f32 bits), each cage's vertices (f32 bits), triangles (u32) and fixed flags
/// (u8), each coordinates entry's vertices (u32) and weights, φ and ψ (f32 bits);
/// every list preceded by its length (u64). What a reader computes from the arrays
/// it read equals what the writer computed only if every accessor reference still
/// points at the array it was written for.
pub fn rig_data_fingerprint(rig: &Rig) -> String {
    let cages: Vec<CageArrays<'_>> = rig
        .cages
        .iter()
        .map(|c| CageArrays { vertices: c.cage.vertices(), triangles: c.cage.triangles(), fixed: &c.fixed })
        .collect();
    data_fingerprint(&rig.pads, &cages, &rig.coordinates)
}

/// A cage's stored arrays, before [`fatpad_core::green::Cage::new`] checks them.
pub(crate) struct CageArrays<'a> {
    pub vertices: &'a [DVec3],
    pub triangles: &'a [[u32; 3]],
    pub fixed: &'a [bool],
}

/// [`rig_data_fingerprint`] of the parts (a reader checks it before building cages).
pub(crate) fn data_fingerprint(
    pads: &[Pad],
    cages: &[CageArrays<'_>],
    coordinates: &[HandleCoordinates],
) -> String {
    let mut h = Fnv1a::new();
    let len = |h: &mut Fnv1a, n: usize| h.bytes(&(n as u64).to_le_bytes());
    let u32s = |h: &mut Fnv1a, v: &mut dyn Iterator<Item = u32>| {
        let v: Vec<u32> = v.collect();
        len(h, v.len());
        v.iter().for_each(|x| h.bytes(&x.to_le_bytes()));
    };
    let f32s = |h: &mut Fnv1a, v: &mut dyn Iterator<Item = f64>| {
        let v: Vec<f64> = v.collect();
        len(h, v.len());
        v.iter().for_each(|&x| h.bytes(&(x as f32).to_bits().to_le_bytes()));
    };
    for pad in pads {
        u32s(&mut h, &mut pad.vertices.iter().copied());
        u32s(&mut h, &mut pad.movable.iter().map(|m| m.0));
        f32s(&mut h, &mut pad.movable.iter().map(|m| m.1));
    }
    for c in cages {
        f32s(&mut h, &mut c.vertices.iter().flat_map(|p| [p.x, p.y, p.z]));
        u32s(&mut h, &mut c.triangles.iter().flatten().copied());
        len(&mut h, c.fixed.len());
        h.bytes(&c.fixed.iter().map(|&f| u8::from(f)).collect::<Vec<_>>());
    }
    for c in coordinates {
        u32s(&mut h, &mut c.vertices.iter().copied());
        for v in [&c.weights, &c.phi, &c.psi] {
            f32s(&mut h, &mut v.iter().copied());
        }
    }
    format!("fnv1a64:{:016x}", h.0)
}

/// Who a rig is: its handles by name (in the rig's order), its welded vertex and
/// triangle counts, and the fingerprint of its rest face ([`face_fingerprint`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RigIdentity {
    /// Handle names, in the rig's order.
    pub handles: Vec<String>,
    /// Welded vertex count.
    pub welded_vertices: usize,
    /// Welded triangle count.
    pub triangles: usize,
    /// [`face_fingerprint`] of the rest positions and triangles.
    pub fingerprint: String,
}

impl RigIdentity {
    /// The identity of `rig`.
    pub fn of(rig: &Rig) -> Self {
        Self {
            handles: rig.handles.iter().map(|h| h.name.clone()).collect(),
            welded_vertices: rig.rest.len(),
            triangles: rig.triangles.len(),
            fingerprint: face_fingerprint(&rig.rest, &rig.triangles),
        }
    }

    /// `{"handles": [...], "weldedVertices": N, "triangles": T, "fingerprint": "fnv1a64:…"}`.
    pub fn to_value(&self) -> Value {
        json!({
            "handles": self.handles,
            "weldedVertices": self.welded_vertices,
            "triangles": self.triangles,
            "fingerprint": self.fingerprint,
        })
    }

    /// Whether both name the same set of handles (order aside).
    pub fn same_handles(&self, other: &RigIdentity) -> bool {
        let mut a: Vec<&str> = self.handles.iter().map(String::as_str).collect();
        let mut b: Vec<&str> = other.handles.iter().map(String::as_str).collect();
        a.sort_unstable();
        b.sort_unstable();
        a == b
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fingerprint_sees_a_moved_vertex_and_a_renumbered_triangle() {
        let rest = vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z];
        let tris = vec![[0, 1, 2], [0, 2, 3]];
        let f = face_fingerprint(&rest, &tris);
        assert!(f.starts_with("fnv1a64:") && f.len() == 8 + 16, "{f}");
        assert_eq!(f, face_fingerprint(&rest, &tris), "deterministic");
        let mut moved = rest.clone();
        moved[3].z = 1.0 + f64::from(f32::EPSILON);
        assert_ne!(f, face_fingerprint(&moved, &tris));
        assert_ne!(f, face_fingerprint(&rest, &[[1, 2, 0], [0, 2, 3]]));
        // A difference below f32 precision is the same stored face.
        let mut tiny = rest.clone();
        tiny[3].z = 1.0 + 1e-12;
        assert_eq!(f, face_fingerprint(&tiny, &tris));
    }
}
