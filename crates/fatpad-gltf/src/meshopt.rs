//! `EXT_meshopt_compression` (and `KHR_meshopt_compression` with version-0 streams): buffer
//! views stored as meshoptimizer streams, decoded with the pure-Rust `meshopt-rs` decoder
//! (`gltf-transform meshopt` writes them; the web often ships heads this way).
//!
//! A compressed view names its compressed bytes (`buffer`, `byteOffset`, `byteLength`), the
//! decoded size (`count` × `byteStride`), the codec (`mode`: `ATTRIBUTES`, `TRIANGLES`,
//! `INDICES`) and a filter applied after decoding (`NONE`, `OCTAHEDRAL`, `QUATERNION`,
//! `EXPONENTIAL`). The view's own `buffer` is then usually a *fallback* buffer with no data
//! (`"extensions": {"EXT_meshopt_compression": {"fallback": true}}`).
//!
//! Limits: attribute strides are multiples of 4 up to [`MAX_ATTRIBUTE_STRIDE`] (the decoder is
//! generic over the vertex size; every attribute layout glTF writers emit fits); the decoded
//! bytes are charged to the file's decode budget before they are allocated. Anything else is
//! an [`ImportError::Unsupported`] or [`ImportError::Compressed`] naming the view.

use serde_json::Value;

use crate::ImportError;

/// The extension names read here.
pub(crate) const EXTENSIONS: [&str; 2] = ["EXT_meshopt_compression", "KHR_meshopt_compression"];

/// The largest `byteStride` of an `ATTRIBUTES` stream read.
pub const MAX_ATTRIBUTE_STRIDE: usize = 64;

/// The codec of a compressed view.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Mode {
    Attributes,
    Triangles,
    Indices,
}

/// The filter applied to decoded attributes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Filter {
    None,
    Octahedral,
    Quaternion,
    Exponential,
}

/// One compressed buffer view, as its extension object declares it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Compressed {
    pub buffer: usize,
    pub offset: usize,
    pub length: usize,
    pub stride: usize,
    pub count: usize,
    pub mode: Mode,
    pub filter: Filter,
}

impl Compressed {
    /// Bytes the decoded view holds (`count` × `byteStride`), `None` on overflow.
    pub fn decoded_len(&self) -> Option<usize> {
        self.count.checked_mul(self.stride)
    }

    /// Bytes decoding allocates at most (an index stream is decoded as 32-bit first): what is
    /// charged to the decode budget before it starts.
    pub fn decode_cost(&self) -> Option<usize> {
        let len = self.decoded_len()?;
        match self.mode {
            Mode::Attributes => Some(len),
            Mode::Triangles | Mode::Indices => len.checked_add(self.count.checked_mul(4)?),
        }
    }
}

fn compressed_error(view: usize, reason: impl Into<String>) -> ImportError {
    ImportError::Compressed { view, reason: reason.into() }
}

/// The compression extension object of a buffer view's JSON, if it has one.
fn extension_of(view: &Value) -> Option<&Value> {
    let ext = view.get("extensions")?;
    EXTENSIONS.iter().find_map(|name| ext.get(*name))
}

/// Whether buffer `b`'s JSON marks it as a fallback (a buffer with no data of its own).
pub(crate) fn is_fallback(buffer: &Value) -> bool {
    buffer.get("extensions").is_some_and(|ext| {
        EXTENSIONS
            .iter()
            .any(|name| ext.get(*name).and_then(|e| e.get("fallback")) == Some(&Value::Bool(true)))
    })
}

/// Every buffer view's compression, `None` for a plain view; a malformed extension object is an
/// error naming the view.
pub(crate) fn views_of(doc: &Value) -> Result<Vec<Option<Compressed>>, ImportError> {
    let Some(views) = doc.get("bufferViews").and_then(Value::as_array) else { return Ok(Vec::new()) };
    views.iter().enumerate().map(|(i, v)| extension_of(v).map(|e| parse(i, e)).transpose()).collect()
}

fn parse(view: usize, e: &Value) -> Result<Compressed, ImportError> {
    let number = |key: &str, default: Option<usize>| -> Result<usize, ImportError> {
        match e.get(key) {
            None => default.ok_or_else(|| compressed_error(view, format!("no {key}"))),
            Some(v) => v
                .as_u64()
                .and_then(|n| usize::try_from(n).ok())
                .ok_or_else(|| compressed_error(view, format!("{key} is not a count"))),
        }
    };
    let mode = match e.get("mode").and_then(Value::as_str) {
        Some("ATTRIBUTES") => Mode::Attributes,
        Some("TRIANGLES") => Mode::Triangles,
        Some("INDICES") => Mode::Indices,
        _ => return Err(compressed_error(view, "mode is not ATTRIBUTES, TRIANGLES or INDICES")),
    };
    let filter = match e.get("filter").map(|f| f.as_str()) {
        None | Some(Some("NONE")) => Filter::None,
        Some(Some("OCTAHEDRAL")) => Filter::Octahedral,
        Some(Some("QUATERNION")) => Filter::Quaternion,
        Some(Some("EXPONENTIAL")) => Filter::Exponential,
        _ => return Err(compressed_error(view, "filter is not NONE, OCTAHEDRAL, QUATERNION or EXPONENTIAL")),
    };
    let c = Compressed {
        buffer: number("buffer", None)?,
        offset: number("byteOffset", Some(0))?,
        length: number("byteLength", None)?,
        stride: number("byteStride", None)?,
        count: number("count", None)?,
        mode,
        filter,
    };
    let stride_ok = match c.mode {
        Mode::Attributes => c.stride % 4 == 0 && (4..=256).contains(&c.stride),
        Mode::Triangles | Mode::Indices => c.stride == 2 || c.stride == 4,
    };
    if !stride_ok {
        return Err(compressed_error(view, format!("byteStride {} is not valid for {:?}", c.stride, c.mode)));
    }
    if c.mode == Mode::Triangles && c.count % 3 != 0 {
        return Err(compressed_error(view, format!("count {} of TRIANGLES is not a multiple of 3", c.count)));
    }
    if c.mode != Mode::Attributes && c.filter != Filter::None {
        return Err(compressed_error(view, "a filter on an index stream"));
    }
    let filter_ok = match c.filter {
        Filter::None | Filter::Exponential => true,
        Filter::Octahedral => c.stride == 4 || c.stride == 8,
        Filter::Quaternion => c.stride == 8,
    };
    if !filter_ok {
        return Err(compressed_error(view, format!("filter {:?} with byteStride {}", c.filter, c.stride)));
    }
    if c.mode == Mode::Attributes && c.stride > MAX_ATTRIBUTE_STRIDE {
        return Err(ImportError::Unsupported {
            what: format!(
                "buffer view {view}: compressed attributes of byteStride {} (at most {MAX_ATTRIBUTE_STRIDE} is read)",
                c.stride
            ),
        });
    }
    Ok(c)
}

/// Without the `meshopt` feature nothing decodes (such files are refused at parsing).
#[cfg(not(feature = "meshopt"))]
pub(crate) fn decode(view: usize, _: &Compressed, _: &[u8]) -> Result<Vec<u8>, ImportError> {
    Err(compressed_error(view, "this build does not decode meshopt streams"))
}

/// Decodes view `view` from its compressed bytes `data` (already cut to `byteOffset` /
/// `byteLength`): `count` × `byteStride` bytes.
#[cfg(feature = "meshopt")]
pub(crate) fn decode(view: usize, c: &Compressed, data: &[u8]) -> Result<Vec<u8>, ImportError> {
    let len = c.decoded_len().ok_or_else(|| compressed_error(view, "count × byteStride overflows"))?;
    let failed =
        |e: &dyn std::fmt::Debug| compressed_error(view, format!("the stream does not decode ({e:?})"));
    let mut out = vec![0u8; len];
    match c.mode {
        Mode::Attributes => {
            decode_attributes(&mut out, c.stride, data).map_err(|e| failed(&e))?;
            apply_filter(&mut out, c.stride, c.filter);
        }
        Mode::Triangles | Mode::Indices => {
            let mut indices = vec![0u32; c.count];
            if c.mode == Mode::Triangles {
                meshopt_rs::index::buffer::decode_index_buffer(&mut indices, data).map_err(|e| failed(&e))?;
            } else {
                meshopt_rs::index::sequence::decode_index_sequence(&mut indices, data)
                    .map_err(|e| failed(&e))?;
            }
            if c.stride == 2 {
                for (o, i) in out.chunks_exact_mut(2).zip(&indices) {
                    // A 16-bit stream keeps the low half, as meshoptimizer's decoder writes it.
                    o.copy_from_slice(&(*i as u16).to_le_bytes());
                }
            } else {
                for (o, i) in out.chunks_exact_mut(4).zip(&indices) {
                    o.copy_from_slice(&i.to_le_bytes());
                }
            }
        }
    }
    Ok(out)
}

#[cfg(feature = "meshopt")]
/// The vertex codec over `stride`-byte vertices (a multiple of 4, at most
/// [`MAX_ATTRIBUTE_STRIDE`], checked by [`views_of`]).
fn decode_attributes(
    out: &mut [u8],
    stride: usize,
    data: &[u8],
) -> Result<(), meshopt_rs::vertex::DecodeError> {
    fn run<const N: usize>(out: &mut [u8], data: &[u8]) -> Result<(), meshopt_rs::vertex::DecodeError> {
        let mut vertices = vec![[0u8; N]; out.len() / N];
        meshopt_rs::vertex::buffer::decode_vertex_buffer(&mut vertices, data)?;
        for (o, v) in out.chunks_exact_mut(N).zip(&vertices) {
            o.copy_from_slice(v);
        }
        Ok(())
    }
    macro_rules! strides {
        ($($n:literal)*) => {
            match stride {
                $($n => run::<$n>(out, data),)*
                _ => unreachable!("stride checked by views_of"),
            }
        };
    }
    strides!(4 8 12 16 20 24 28 32 36 40 44 48 52 56 60 64)
}

#[cfg(feature = "meshopt")]
/// The filter after the vertex codec, in place (combinations checked by [`views_of`]).
fn apply_filter(out: &mut [u8], stride: usize, filter: Filter) {
    match (filter, stride) {
        (Filter::None, _) => {}
        (Filter::Octahedral, 4) => {
            let mut v: Vec<[u8; 4]> = out.chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]).collect();
            meshopt_rs::vertex::filter::decode_filter_oct_8(&mut v);
            out.copy_from_slice(v.as_flattened());
        }
        (Filter::Octahedral | Filter::Quaternion, _) => {
            let mut v: Vec<[u16; 4]> = out
                .chunks_exact(8)
                .map(|c| std::array::from_fn(|k| u16::from_le_bytes([c[2 * k], c[2 * k + 1]])))
                .collect();
            if filter == Filter::Octahedral {
                meshopt_rs::vertex::filter::decode_filter_oct_16(&mut v);
            } else {
                meshopt_rs::vertex::filter::decode_filter_quat(&mut v);
            }
            for (o, x) in out.chunks_exact_mut(2).zip(v.as_flattened()) {
                o.copy_from_slice(&x.to_le_bytes());
            }
        }
        (Filter::Exponential, _) => {
            let mut v: Vec<u32> =
                out.chunks_exact(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
            meshopt_rs::vertex::filter::decode_filter_exp(&mut v);
            for (o, x) in out.chunks_exact_mut(4).zip(&v) {
                o.copy_from_slice(&x.to_le_bytes());
            }
        }
    }
}

#[cfg(all(test, feature = "meshopt"))]
mod tests {
    use super::*;
    use serde_json::json;

    fn view(e: Value) -> Result<Compressed, ImportError> {
        let doc = json!({"bufferViews": [{"buffer": 1, "byteLength": 12, "extensions": {"EXT_meshopt_compression": e}}]});
        views_of(&doc).map(|mut v| v.remove(0).expect("compressed"))
    }

    #[test]
    fn attributes_round_trip_through_the_codec() {
        // 100 vertices of 12 bytes (three f32), smooth values as positions are.
        let vertices: Vec<[u8; 12]> = (0..100)
            .map(|i| {
                let p = [i as f32 * 0.01, (i as f32 * 0.1).sin(), 0.5];
                let mut b = [0u8; 12];
                for (k, x) in p.iter().enumerate() {
                    b[4 * k..4 * k + 4].copy_from_slice(&x.to_le_bytes());
                }
                b
            })
            .collect();
        let mut encoded = vec![0u8; meshopt_rs::vertex::buffer::encode_vertex_buffer_bound(100, 12)];
        let n = meshopt_rs::vertex::buffer::encode_vertex_buffer(
            &mut encoded,
            &vertices,
            meshopt_rs::vertex::VertexEncodingVersion::V0,
        )
        .expect("encodes");
        let c =
            view(json!({"buffer": 0, "byteLength": n, "byteStride": 12, "count": 100, "mode": "ATTRIBUTES"}))
                .expect("ok");
        let decoded = decode(0, &c, &encoded[..n]).expect("ok");
        assert_eq!(decoded, vertices.as_flattened());
        // A cut stream is an error naming the view, not a panic.
        let err = decode(3, &c, &encoded[..n / 2]).expect_err("refused");
        assert!(err.to_string().starts_with("buffer view 3: EXT_meshopt_compression:"), "{err}");
    }

    #[test]
    fn triangles_round_trip_at_both_index_sizes() {
        let indices: Vec<u32> = (0..30u32).flat_map(|i| [i, i + 1, i + 2]).collect();
        let mut encoded = vec![0u8; meshopt_rs::index::buffer::encode_index_buffer_bound(indices.len(), 40)];
        let n = meshopt_rs::index::buffer::encode_index_buffer(
            &mut encoded,
            &indices,
            meshopt_rs::index::IndexEncodingVersion::V1,
        )
        .expect("encodes");
        for stride in [2usize, 4] {
            let c = view(json!({"buffer": 0, "byteLength": n, "byteStride": stride, "count": indices.len(), "mode": "TRIANGLES"}))
                .expect("ok");
            let decoded = decode(0, &c, &encoded[..n]).expect("ok");
            let back: Vec<u32> = decoded
                .chunks_exact(stride)
                .map(|b| {
                    if stride == 2 {
                        u16::from_le_bytes([b[0], b[1]]) as u32
                    } else {
                        u32::from_le_bytes([b[0], b[1], b[2], b[3]])
                    }
                })
                .collect();
            // The codec may rotate a triangle's corners (its winding kept): compare rotated to
            // the smallest corner first.
            let canonical = |t: &[u32]| {
                let k = (0..3).min_by_key(|&k| t[k]).unwrap_or(0);
                [t[k], t[(k + 1) % 3], t[(k + 2) % 3]]
            };
            let a: Vec<_> = back.chunks_exact(3).map(canonical).collect();
            let b: Vec<_> = indices.chunks_exact(3).map(canonical).collect();
            assert_eq!(a, b);
        }
    }

    #[test]
    fn malformed_extensions_name_the_view() {
        let base = json!({"buffer": 0, "byteLength": 10, "byteStride": 12, "count": 3, "mode": "ATTRIBUTES"});
        let with = |k: &str, v: Value| {
            let mut e = base.clone();
            e[k] = v;
            view(e).expect_err("refused").to_string()
        };
        assert_eq!(
            with("mode", json!("POINTS")),
            "buffer view 0: EXT_meshopt_compression: mode is not ATTRIBUTES, TRIANGLES or INDICES"
        );
        assert_eq!(
            with("byteStride", json!(6)),
            "buffer view 0: EXT_meshopt_compression: byteStride 6 is not valid for Attributes"
        );
        assert_eq!(with("count", json!(-1)), "buffer view 0: EXT_meshopt_compression: count is not a count");
        assert_eq!(
            with("filter", json!("QUATERNION")),
            "buffer view 0: EXT_meshopt_compression: filter Quaternion with byteStride 12"
        );
        assert!(with("byteStride", json!(128))
            .starts_with("unsupported: buffer view 0: compressed attributes of byteStride 128"));
        let mut e = base.clone();
        e["mode"] = json!("TRIANGLES");
        e["byteStride"] = json!(2);
        e["count"] = json!(4);
        assert!(view(e).expect_err("refused").to_string().contains("not a multiple of 3"));
    }

    #[test]
    fn octahedral_filter_matches_the_decoders_own_vectors() {
        // meshoptimizer's published 8-bit octahedral vectors (the meshopt-rs test data).
        let mut data = vec![0u8, 1, 127, 0, 0, 187, 127, 1, 255, 1, 127, 0, 14, 130, 127, 1];
        apply_filter(&mut data, 4, Filter::Octahedral);
        assert_eq!(data, [0, 1, 127, 0, 0, 159, 82, 1, 255, 1, 127, 0, 1, 130, 241, 1]);
    }
}
