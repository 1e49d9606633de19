//! Reading glTF accessors with checked arithmetic: every offset, stride and count
//! is bounds-checked against its buffer view, so a malformed file gives an
//! [`ImportError`] instead of a panic. Each decode is charged to the file's
//! decode budget ([`crate::policy`]) before anything is allocated.
//!
//! This module knows nothing of how buffers are found: the asset hands it bytes
//! through [`Source`] (so `import.rs` depends on it, not the other way round).

use gltf::json::accessor::{ComponentType, GenericComponentType, IndexComponentType, Type};
use gltf::json::validation::Checked;
use gltf::json::Root;

use crate::ImportError;

/// What accessor decoding needs from an asset: its JSON, buffer view bytes, and
/// the decode budget.
pub(crate) trait Source {
    /// The glTF document.
    fn root(&self) -> &Root;
    /// The bytes of buffer view `view` and its byte stride, checked against its
    /// buffer; `accessor` names the referring accessor in errors.
    fn view_bytes(&self, view: usize, accessor: usize) -> Result<(&[u8], Option<usize>), ImportError>;
    /// Charges `bytes` of decoded data for accessor `accessor` (once per accessor).
    fn charge_accessor(&self, accessor: usize, bytes: u64) -> Result<(), ImportError>;
}

/// Accessors without a buffer view are zero-filled (then patched by sparse data);
/// their count comes from the JSON alone, so it is capped to keep a corrupt count
/// from allocating gigabytes: 2^24 elements is four times a dense scanned head.
pub const MAX_ZERO_FILLED_ELEMENTS: usize = 1 << 24;

/// An accessor's values converted to f64: `count` elements of `components` values,
/// row-major. Normalized integers are mapped to [0, 1] or [−1, 1] by the glTF
/// rules; plain integers keep their value; sparse substitutions are applied.
#[derive(Clone, Debug, PartialEq)]
pub struct AccessorData {
    /// Number of elements.
    pub count: usize,
    /// Values per element (1 for SCALAR, 3 for VEC3, 16 for MAT4).
    pub components: usize,
    /// `count × components` values.
    pub values: Vec<f64>,
}

impl AccessorData {
    /// The elements, each a slice of `components` values.
    pub fn elements(&self) -> impl Iterator<Item = &[f64]> {
        self.values.chunks_exact(self.components.max(1))
    }
}

/// The name the glTF spec gives an accessor type.
pub(crate) fn type_name(t: Type) -> &'static str {
    match t {
        Type::Scalar => "SCALAR",
        Type::Vec2 => "VEC2",
        Type::Vec3 => "VEC3",
        Type::Vec4 => "VEC4",
        Type::Mat2 => "MAT2",
        Type::Mat3 => "MAT3",
        Type::Mat4 => "MAT4",
    }
}

/// One component at byte `at` of `data`, converted to f64 (0 if out of bounds,
/// which the callers' bounds checks rule out).
fn component(data: &[u8], at: usize, ct: ComponentType, normalized: bool) -> f64 {
    let bytes = |n: usize| at.checked_add(n).and_then(|end| data.get(at..end));
    let value = match ct {
        ComponentType::I8 => bytes(1).map(|b| {
            let v = f64::from(b[0] as i8);
            if normalized {
                (v / 127.0).max(-1.0)
            } else {
                v
            }
        }),
        ComponentType::U8 => bytes(1).map(|b| {
            let v = f64::from(b[0]);
            if normalized {
                v / 255.0
            } else {
                v
            }
        }),
        ComponentType::I16 => bytes(2).map(|b| {
            let v = f64::from(i16::from_le_bytes([b[0], b[1]]));
            if normalized {
                (v / 32767.0).max(-1.0)
            } else {
                v
            }
        }),
        ComponentType::U16 => bytes(2).map(|b| {
            let v = f64::from(u16::from_le_bytes([b[0], b[1]]));
            if normalized {
                v / 65535.0
            } else {
                v
            }
        }),
        ComponentType::U32 => bytes(4).map(|b| f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))),
        ComponentType::F32 => bytes(4).map(|b| f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]]))),
    };
    value.unwrap_or(0.0)
}

/// `offset + stride·(count−1) + element` without overflow: the end of the last element.
fn span_end(offset: usize, stride: usize, count: usize, element: usize) -> Option<usize> {
    if count == 0 {
        return Some(offset);
    }
    stride.checked_mul(count - 1)?.checked_add(element)?.checked_add(offset)
}

fn to_usize(v: u64) -> Option<usize> {
    usize::try_from(v).ok()
}

/// Reads accessor `index` of `src` as f64 values. `from` names the referring element
/// for the error when the accessor does not exist.
pub(crate) fn read_accessor(
    src: &impl Source,
    index: usize,
    from: &str,
) -> Result<AccessorData, ImportError> {
    let root = src.root();
    let a = root.accessors.get(index).ok_or_else(|| ImportError::BrokenReference {
        from: from.to_string(),
        kind: "accessor",
        index,
        count: root.accessors.len(),
    })?;
    let err = |reason: String| ImportError::InvalidAccessor { accessor: index, reason };
    let Checked::Valid(ty) = a.type_ else {
        return Err(err("unknown type".into()));
    };
    let Checked::Valid(GenericComponentType(ct)) = a.component_type else {
        return Err(err("unknown componentType".into()));
    };
    if a.normalized && matches!(ct, ComponentType::F32 | ComponentType::U32) {
        return Err(err("normalized is not allowed for FLOAT or UNSIGNED_INT".into()));
    }
    if matches!(ty, Type::Mat2 | Type::Mat3 | Type::Mat4) && ct.size() < 4 {
        // Matrix columns of 1- and 2-byte components are padded to 4 bytes.
        return Err(ImportError::Unsupported {
            what: format!("accessor {index}: {} with {}-byte components", type_name(ty), ct.size()),
        });
    }
    let components = ty.multiplicity();
    let element = components * ct.size();
    let count = to_usize(a.count.0).ok_or_else(|| err(format!("count {} is too large", a.count.0)))?;
    // Decoded size, charged before anything is allocated (zero-filled ones too).
    let decoded = (count as u64).checked_mul(components as u64 * 8);
    let decoded = decoded.ok_or_else(|| err(format!("count {count} is too large")))?;
    src.charge_accessor(index, decoded)?;
    let mut values = match a.buffer_view {
        Some(view) => {
            let (data, stride) = src.view_bytes(view.value(), index)?;
            let stride = stride.unwrap_or(element);
            if stride < element {
                return Err(err(format!("byteStride {stride} is smaller than an element ({element} bytes)")));
            }
            let offset = a.byte_offset.map_or(Some(0), |o| to_usize(o.0));
            let end = offset.and_then(|o| span_end(o, stride, count, element));
            let (Some(offset), Some(end)) = (offset, end) else {
                return Err(err("byteOffset and count overflow".into()));
            };
            if end > data.len() {
                return Err(err(format!(
                    "{count} elements from byte {offset} (stride {stride}) need {end} bytes but \
                     buffer view {} has {}",
                    view.value(),
                    data.len()
                )));
            }
            let mut values = Vec::with_capacity(count * components);
            for i in 0..count {
                let base = offset + i * stride;
                for c in 0..components {
                    values.push(component(data, base + c * ct.size(), ct, a.normalized));
                }
            }
            values
        }
        None => {
            if count > MAX_ZERO_FILLED_ELEMENTS {
                return Err(err(format!(
                    "count {count} without a buffer view exceeds {MAX_ZERO_FILLED_ELEMENTS}"
                )));
            }
            vec![0.0; count * components]
        }
    };
    if let Some(sparse) = &a.sparse {
        let n = to_usize(sparse.count.0).ok_or_else(|| err("sparse count is too large".into()))?;
        let Checked::Valid(IndexComponentType(ict)) = sparse.indices.component_type else {
            return Err(err("unknown sparse indices componentType".into()));
        };
        if !matches!(ict, ComponentType::U8 | ComponentType::U16 | ComponentType::U32) {
            return Err(err("sparse indices must be unsigned integers".into()));
        }
        let (idata, _) = src.view_bytes(sparse.indices.buffer_view.value(), index)?;
        let (vdata, _) = src.view_bytes(sparse.values.buffer_view.value(), index)?;
        let ioff = to_usize(sparse.indices.byte_offset.0);
        let voff = to_usize(sparse.values.byte_offset.0);
        let iend = ioff.and_then(|o| span_end(o, ict.size(), n, ict.size()));
        let vend = voff.and_then(|o| span_end(o, element, n, element));
        let (Some(ioff), Some(voff), Some(iend), Some(vend)) = (ioff, voff, iend, vend) else {
            return Err(err("sparse offsets overflow".into()));
        };
        if iend > idata.len() || vend > vdata.len() {
            return Err(err(format!("sparse data ({n} entries) runs past its buffer view")));
        }
        for k in 0..n {
            let target = component(idata, ioff + k * ict.size(), ict, false) as usize;
            if target >= count {
                return Err(err(format!("sparse index {target} (entry {k}) is past count {count}")));
            }
            for c in 0..components {
                let v = component(vdata, voff + k * element + c * ct.size(), ct, a.normalized);
                if let Some(slot) = values.get_mut(target * components + c) {
                    *slot = v;
                }
            }
        }
    }
    Ok(AccessorData { count, components, values })
}

/// The declared type of accessor `index`, if it exists and is valid.
pub(crate) fn accessor_type(root: &Root, index: usize) -> Option<(Type, ComponentType, bool)> {
    let a = root.accessors.get(index)?;
    match (a.type_, a.component_type) {
        (Checked::Valid(t), Checked::Valid(GenericComponentType(c))) => Some((t, c, a.normalized)),
        _ => None,
    }
}
