//! The resource policy: what a model file may make fatpad read and allocate.
//!
//! One place for every limit applied to untrusted input (a `.gltf`, `.glb` or
//! `.obj` from anywhere):
//!
//! - **External buffers** resolve only inside the model's folder. A buffer `uri` is
//!   percent-decoded first (invalid UTF-8 or a NUL refused), then must be a relative
//!   path without a scheme (`http:`, `file:`, `C:`), without a leading `/` or `\`,
//!   without a `..` component and without backslashes ([`relative_uri_path`]; the page
//!   applies the same rule to URLs relative to the model). Natively
//!   ([`FileResolver`]) the joined path is canonicalized and must still lie below the
//!   canonical model folder, so a symlink cannot lead out; it must be a regular file
//!   (no `/dev/zero`, FIFO or socket: checked before opening, opened non-blocking,
//!   checked again on the open file) of at most [`MAX_EXTERNAL_BYTES`], a size read
//!   from its metadata before any byte is.
//! - **Decode budget**: the bytes a file may make the reader allocate for decoded
//!   data (every accessor decoded to f64, zero-filled accessors without a
//!   `bufferView` included, each accessor counted once however many primitives or
//!   rig fields share it; plus the assembled vertices, triangles and morph target
//!   offsets, which grow with each primitive that shares an accessor) is
//!   [`default_decode_budget`] of the input size: `max(64 MiB, 64 × input bytes)`,
//!   capped at 1 GiB. `public/rig.glb` decodes to 5× its size. Input bytes are the
//!   document plus the external buffers it loaded. Only an explicit override lifts the
//!   budget ([`set_decode_budget_override`]; `fatpad --decode-budget MIB`).
//! - **Geometry range**: see [`fatpad_core::mesh::MAX_COORDINATE`] (|x| ≤ 1e5 model
//!   units, a bounding box of at least [`fatpad_core::mesh::MIN_EXTENT`]), checked by
//!   [`fatpad_core::TriMesh::validate`] on every imported mesh.

use std::cell::Cell;
use std::collections::HashSet;
#[cfg(not(target_arch = "wasm32"))]
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use std::cell::RefCell;

/// One mebibyte.
const MIB: u64 = 1 << 20;

/// Budget floor: a file of any size may decode this much.
pub const DECODE_BUDGET_MIN: u64 = 64 * MIB;
/// Budget per input byte.
pub const DECODE_BUDGET_FACTOR: u64 = 64;
/// Budget ceiling, whatever the input size (only an explicit override lifts it).
pub const DECODE_BUDGET_CEILING: u64 = 1 << 30;
/// The largest external buffer file read (its size is checked before reading).
pub const MAX_EXTERNAL_BYTES: u64 = 1 << 30;

/// 0: no override (the default rule applies).
static OVERRIDE: AtomicU64 = AtomicU64::new(0);

/// The decode budget of an input of `input_bytes`: `max(64 MiB, 64 × input)`,
/// capped at 1 GiB; or the explicit override if one is set.
pub fn default_decode_budget(input_bytes: u64) -> u64 {
    match OVERRIDE.load(Ordering::Relaxed) {
        0 => input_bytes.saturating_mul(DECODE_BUDGET_FACTOR).clamp(DECODE_BUDGET_MIN, DECODE_BUDGET_CEILING),
        explicit => explicit,
    }
}

/// Sets (or, with `None`, clears) an explicit decode budget in bytes for every file
/// read afterwards in this process: the only way past the default rule. The
/// `fatpad` command sets it from `--decode-budget`.
pub fn set_decode_budget_override(bytes: Option<u64>) {
    OVERRIDE.store(bytes.map_or(0, |b| b.max(1)), Ordering::Relaxed);
}

/// Why an external resource was not read. Each names the URI as written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ResourceError {
    /// The reader was given no way to load external files (a `.glb`, the page).
    #[error("external file \"{uri}\" is not available here")]
    NotAvailable {
        /// The URI.
        uri: String,
    },
    /// A URI with a scheme (`http:`, `file:`, a drive letter).
    #[error("\"{uri}\" has a scheme; only file names relative to the model are read")]
    Scheme {
        /// The URI.
        uri: String,
    },
    /// An absolute path.
    #[error("\"{uri}\" is an absolute path; only files inside the model's folder are read")]
    Absolute {
        /// The URI.
        uri: String,
    },
    /// A `..` component, a backslash, an empty name or a NUL.
    #[error("\"{uri}\" {reason}; only files inside the model's folder are read")]
    BadPath {
        /// The URI.
        uri: String,
        /// What is wrong (`has a .. component`).
        reason: &'static str,
    },
    /// Percent-decoding gives invalid UTF-8.
    #[error("\"{uri}\" is not valid percent-encoded UTF-8")]
    BadEncoding {
        /// The URI.
        uri: String,
    },
    /// The path leads out of the model's folder (through a symlink).
    #[error("\"{uri}\" resolves outside the model's folder")]
    OutsideFolder {
        /// The URI.
        uri: String,
    },
    /// Not a regular file (a device, FIFO, socket or directory).
    #[error("\"{uri}\" is not a regular file ({kind})")]
    NotRegularFile {
        /// The URI.
        uri: String,
        /// What it is.
        kind: &'static str,
    },
    /// Larger than [`MAX_EXTERNAL_BYTES`].
    #[error("\"{uri}\" is {size} bytes, more than the {limit}-byte limit for an external file")]
    TooLarge {
        /// The URI.
        uri: String,
        /// Its size.
        size: u64,
        /// The limit.
        limit: u64,
    },
    /// The system could not read it.
    #[error("\"{uri}\": {source}")]
    Io {
        /// The URI.
        uri: String,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
}

/// The components of a buffer URI as a relative path inside the model's folder,
/// or why it is refused (see the module documentation). `data:` URIs are not
/// passed here.
pub fn relative_uri_path(uri: &str) -> Result<Vec<String>, ResourceError> {
    let owned = || uri.to_string();
    // A scheme: letters, digits, + - . before the first ':' (RFC 3986), before any '/'.
    if let Some(colon) = uri.find(':') {
        let head = &uri[..colon];
        let slash = uri.find('/').unwrap_or(usize::MAX);
        if colon < slash
            && head.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
            && head.chars().all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c))
        {
            return Err(ResourceError::Scheme { uri: owned() });
        }
    }
    let decoded = percent_encoding::percent_decode_str(uri)
        .decode_utf8()
        .map_err(|_| ResourceError::BadEncoding { uri: owned() })?;
    if decoded.contains('\0') {
        return Err(ResourceError::BadPath { uri: owned(), reason: "contains a NUL" });
    }
    if decoded.contains('\\') {
        return Err(ResourceError::BadPath { uri: owned(), reason: "contains a backslash" });
    }
    if decoded.starts_with('/') {
        return Err(ResourceError::Absolute { uri: owned() });
    }
    // A scheme or drive letter hidden behind percent-encoding (`C%3A/…`).
    if decoded.split('/').next().is_some_and(|first| first.contains(':')) {
        return Err(ResourceError::Scheme { uri: owned() });
    }
    let mut parts = Vec::new();
    for part in decoded.split('/') {
        match part {
            "" | "." => {}
            ".." => return Err(ResourceError::BadPath { uri: owned(), reason: "has a .. component" }),
            p => parts.push(p.to_string()),
        }
    }
    if parts.is_empty() {
        return Err(ResourceError::BadPath { uri: owned(), reason: "names no file" });
    }
    Ok(parts)
}

/// Loads external buffers from the model's folder under the policy.
#[cfg(not(target_arch = "wasm32"))]
#[derive(Clone, Debug)]
pub struct FileResolver {
    base: PathBuf,
    /// The largest file read; [`MAX_EXTERNAL_BYTES`] by default.
    pub max_bytes: u64,
}

#[cfg(not(target_arch = "wasm32"))]
impl FileResolver {
    /// Resolves relative to `base`, the model file's folder.
    pub fn new(base: &Path) -> Self {
        Self { base: base.to_owned(), max_bytes: MAX_EXTERNAL_BYTES }
    }

    /// Reads `uri` (as written in the file) under the policy.
    pub fn load(&self, uri: &str) -> Result<Vec<u8>, ResourceError> {
        let parts = relative_uri_path(uri)?;
        let io = |source| ResourceError::Io { uri: uri.to_string(), source };
        let base = if self.base.as_os_str().is_empty() { Path::new(".") } else { self.base.as_path() };
        let base = base.canonicalize().map_err(io)?;
        let joined = parts.iter().fold(base.clone(), |p, part| p.join(part));
        let real = joined.canonicalize().map_err(io)?;
        if !real.starts_with(&base) {
            return Err(ResourceError::OutsideFolder { uri: uri.to_string() });
        }
        let meta = std::fs::metadata(&real).map_err(io)?;
        self.check_file(uri, &meta)?;
        let file = open_nonblocking(&real).map_err(io)?;
        // The file could have been swapped between the check and the open.
        let meta = file.metadata().map_err(io)?;
        self.check_file(uri, &meta)?;
        let mut bytes = Vec::with_capacity(meta.len() as usize);
        use std::io::Read;
        file.take(self.max_bytes.saturating_add(1)).read_to_end(&mut bytes).map_err(io)?;
        if bytes.len() as u64 > self.max_bytes {
            return Err(ResourceError::TooLarge {
                uri: uri.to_string(),
                size: bytes.len() as u64,
                limit: self.max_bytes,
            });
        }
        Ok(bytes)
    }

    fn check_file(&self, uri: &str, meta: &std::fs::Metadata) -> Result<(), ResourceError> {
        if !meta.is_file() {
            return Err(ResourceError::NotRegularFile { uri: uri.to_string(), kind: file_kind(meta) });
        }
        if meta.len() > self.max_bytes {
            return Err(ResourceError::TooLarge {
                uri: uri.to_string(),
                size: meta.len(),
                limit: self.max_bytes,
            });
        }
        Ok(())
    }
}

#[cfg(not(target_arch = "wasm32"))]
fn file_kind(meta: &std::fs::Metadata) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = meta.file_type();
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() || t.is_block_device() {
            return "a device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if meta.is_dir() {
        "a directory"
    } else {
        "not a plain file"
    }
}

/// Opens for reading without blocking on a FIFO that has no writer.
#[cfg(not(target_arch = "wasm32"))]
fn open_nonblocking(path: &Path) -> std::io::Result<std::fs::File> {
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NONBLOCK);
    }
    options.open(path)
}

/// The file-level decode budget of one asset (see the module documentation).
#[derive(Debug, Default)]
pub(crate) struct Budget {
    /// Bytes of input seen: the document and every external buffer loaded.
    input: Cell<u64>,
    /// Bytes charged so far.
    used: Cell<u64>,
    /// Accessors already charged (each is counted once).
    charged: RefCell<HashSet<usize>>,
}

/// The decode budget is spent: names what asked for more.
#[derive(Debug, Clone)]
pub(crate) struct OverBudget {
    pub used: u64,
    pub asked: u64,
    pub budget: u64,
}

impl Budget {
    pub fn new(input_bytes: usize) -> Self {
        Self { input: Cell::new(input_bytes as u64), ..Self::default() }
    }

    /// Counts an external buffer's bytes as input.
    pub fn add_input(&self, bytes: usize) {
        self.input.set(self.input.get().saturating_add(bytes as u64));
    }

    /// The budget for the input seen so far.
    pub fn limit(&self) -> u64 {
        default_decode_budget(self.input.get())
    }

    /// Charges `bytes`, or refuses if the total would pass the budget.
    pub fn charge(&self, bytes: u64) -> Result<(), OverBudget> {
        let total = self.used.get().saturating_add(bytes);
        let budget = self.limit();
        if total > budget {
            return Err(OverBudget { used: self.used.get(), asked: bytes, budget });
        }
        self.used.set(total);
        Ok(())
    }

    /// Charges accessor `index`'s decoded bytes the first time it is decoded.
    pub fn charge_accessor(&self, index: usize, bytes: u64) -> Result<(), OverBudget> {
        if self.charged.borrow().contains(&index) {
            return Ok(());
        }
        self.charge(bytes)?;
        self.charged.borrow_mut().insert(index);
        Ok(())
    }

    /// Bytes charged so far.
    pub fn used(&self) -> u64 {
        self.used.get()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uris_stay_inside_the_folder() {
        assert_eq!(relative_uri_path("head.bin").expect("plain"), ["head.bin"]);
        assert_eq!(relative_uri_path("bin/my%20head.bin").expect("sub"), ["bin", "my head.bin"]);
        assert_eq!(relative_uri_path("./a//b.bin").expect("dots"), ["a", "b.bin"]);
        for bad in [
            "../etc/passwd",
            "a/../../x",
            "%2e%2e/%2e%2e/etc/passwd",
            "%2E%2E%2Fx",
            "/etc/passwd",
            "%2fetc/passwd",
            "file:///etc/passwd",
            "http://example.com/a.bin",
            "C:/x.bin",
            "C%3A/x.bin",
            "a\\..\\b",
            "%00",
            "%ff%fe",
            "",
            ".",
        ] {
            assert!(relative_uri_path(bad).is_err(), "{bad} must be refused");
        }
    }

    #[test]
    fn budget_rule() {
        assert_eq!(default_decode_budget(0), DECODE_BUDGET_MIN);
        assert_eq!(default_decode_budget(4 * MIB), 256 * MIB);
        assert_eq!(default_decode_budget(1 << 40), DECODE_BUDGET_CEILING);
        let b = Budget::new(100);
        b.charge_accessor(3, DECODE_BUDGET_MIN).expect("fits");
        b.charge_accessor(3, DECODE_BUDGET_MIN).expect("counted once");
        assert!(b.charge(1).is_err());
        assert_eq!(b.used(), DECODE_BUDGET_MIN);
    }
}
