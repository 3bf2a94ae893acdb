//! The one place that knows the HDF5 library: a small writer and reader over
//! `hdf5-pure` (pure Rust, so a fresh machine needs no libhdf5 and no cmake).
//!
//! The rest of the CLI describes files as groups, datasets and attributes through
//! [`H5Writer`] and reads them through [`H5Reader`]; changing the backend means
//! changing this file only.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use hdf5_pure::{AttrValue, DatasetBuilder, FileBuilder, GroupBuilder};

/// A scalar or small array attribute.
#[derive(Clone, Debug, PartialEq)]
pub enum Attr {
    /// A float.
    F64(f64),
    /// An array of floats.
    F64s(Vec<f64>),
    /// A signed integer.
    I64(i64),
    /// An unsigned integer.
    U64(u64),
    /// A flag (stored as a `u8`, as h5py writes numpy bools).
    Bool(bool),
    /// A string (variable length: h5py reads a `str`).
    Str(String),
    /// An array of signed integers.
    I64s(Vec<i64>),
    /// An array of strings (fixed length, as HDF5 keeps string arrays).
    Strs(Vec<String>),
}

impl From<f64> for Attr {
    fn from(v: f64) -> Self {
        Attr::F64(v)
    }
}
impl From<u64> for Attr {
    fn from(v: u64) -> Self {
        Attr::U64(v)
    }
}
impl From<usize> for Attr {
    fn from(v: usize) -> Self {
        Attr::U64(v as u64)
    }
}
impl From<bool> for Attr {
    fn from(v: bool) -> Self {
        Attr::Bool(v)
    }
}
impl From<&str> for Attr {
    fn from(v: &str) -> Self {
        Attr::Str(v.to_string())
    }
}
impl From<String> for Attr {
    fn from(v: String) -> Self {
        Attr::Str(v)
    }
}

impl Attr {
    fn to_hdf5(&self) -> AttrValue {
        match self {
            Attr::F64(v) => AttrValue::F64(*v),
            Attr::F64s(v) => AttrValue::F64Array(v.clone()),
            Attr::I64(v) => AttrValue::I64(*v),
            Attr::U64(v) => AttrValue::U64(*v),
            // HDF5 has no boolean: 0/1 as u8, as h5py writes numpy bools.
            Attr::Bool(v) => AttrValue::U8(*v as u8),
            // Variable-length, so that h5py reads a `str`, not `bytes`.
            Attr::Str(v) => AttrValue::VarLenString(v.clone()),
            Attr::I64s(v) => AttrValue::I64Array(v.clone()),
            Attr::Strs(v) => AttrValue::StringArray(v.clone()),
        }
    }

    /// An attribute as read, when it is of a kind this layer writes (numbers,
    /// number arrays, strings).
    pub fn from_hdf5(v: &AttrValue) -> Option<Attr> {
        Some(match v {
            AttrValue::F64(x) => Attr::F64(*x),
            AttrValue::F64Array(x) => Attr::F64s(x.clone()),
            AttrValue::I64(x) => Attr::I64(*x),
            AttrValue::I64Array(x) => Attr::I64s(x.clone()),
            AttrValue::U64(x) => Attr::U64(*x),
            AttrValue::U8(x) => Attr::U64(u64::from(*x)),
            AttrValue::VarLenString(x) | AttrValue::String(x) | AttrValue::AsciiString(x) => {
                Attr::Str(x.clone())
            }
            AttrValue::StringArray(x) => Attr::Strs(x.clone()),
            _ => return None,
        })
    }
}

/// The names a string attribute lists, comma-separated, as the files keep lists
/// of fields, stages and columns (`"position,velocity"`); none for an empty or
/// absent attribute.
pub fn listed_names(
    attrs: &std::collections::HashMap<String, AttrValue>,
    key: &str,
) -> Vec<String> {
    attrs
        .get(key)
        .and_then(|v| v.as_str())
        .unwrap_or("")
        .split(',')
        .filter(|n| !n.is_empty())
        .map(String::from)
        .collect()
}

/// Dataset contents.
#[derive(Clone, Debug, PartialEq)]
pub enum Data {
    /// Floats.
    F64(Vec<f64>),
    /// Unsigned 64-bit integers.
    U64(Vec<u64>),
    /// Unsigned 32-bit integers.
    U32(Vec<u32>),
    /// Bytes (flags).
    U8(Vec<u8>),
    /// Strings.
    Strings(Vec<String>),
}

impl Data {
    fn len(&self) -> usize {
        match self {
            Data::F64(v) => v.len(),
            Data::U64(v) => v.len(),
            Data::U32(v) => v.len(),
            Data::U8(v) => v.len(),
            Data::Strings(v) => v.len(),
        }
    }
}

struct DatasetSpec {
    data: Data,
    shape: Vec<u64>,
    attrs: Vec<(String, Attr)>,
    /// The chunk length of a rank-1, unlimited dataset that [`H5Editor::append`]
    /// can grow.
    extendable: Option<u64>,
}

#[derive(Default)]
struct GroupSpec {
    attrs: Vec<(String, Attr)>,
    datasets: Vec<(String, DatasetSpec)>,
}

/// Builds a whole file in memory, then writes it atomically: to a temporary file
/// beside the target, renamed over it only once complete, so a failed or killed
/// write never leaves a partial file under the requested name.
#[derive(Default)]
pub struct H5Writer {
    /// Group path ("" = root, "a/b" nested) to contents.
    groups: BTreeMap<String, GroupSpec>,
}

impl H5Writer {
    /// An empty file.
    pub fn new() -> Self {
        Self::default()
    }

    fn group_mut(&mut self, path: &str) -> &mut GroupSpec {
        let path = path.trim_matches('/');
        // Make every ancestor exist so that the tree can be built bottom-up.
        let mut prefix = String::new();
        for part in path.split('/').filter(|p| !p.is_empty()) {
            if !prefix.is_empty() {
                prefix.push('/');
            }
            prefix.push_str(part);
            self.groups.entry(prefix.clone()).or_default();
        }
        self.groups.entry(path.to_string()).or_default()
    }

    /// Sets an attribute on the group at `group` ("" or "/" for the root).
    pub fn attr(&mut self, group: &str, name: &str, value: impl Into<Attr>) -> &mut Self {
        self.group_mut(group)
            .attrs
            .push((name.to_string(), value.into()));
        self
    }

    /// Adds a dataset `group/name` of the given shape (row-major) and attributes.
    ///
    /// Panics if the shape does not match the data: that is a bug in the caller,
    /// never a consequence of user input.
    pub fn dataset(
        &mut self,
        group: &str,
        name: &str,
        data: Data,
        shape: &[usize],
        attrs: Vec<(&str, Attr)>,
    ) -> &mut Self {
        let count: usize = shape.iter().product();
        assert_eq!(
            count,
            data.len(),
            "dataset {group}/{name}: shape {shape:?} for {} values",
            data.len()
        );
        let spec = DatasetSpec {
            data,
            shape: shape.iter().map(|&s| s as u64).collect(),
            attrs: attrs.into_iter().map(|(k, v)| (k.to_string(), v)).collect(),
            extendable: None,
        };
        self.group_mut(group)
            .datasets
            .push((name.to_string(), spec));
        self
    }

    /// Adds a rank-1 dataset that [`H5Editor::append`] can grow (a time series),
    /// stored in chunks of `chunk` values.
    pub fn series(
        &mut self,
        group: &str,
        name: &str,
        data: Data,
        chunk: u64,
        attrs: Vec<(&str, Attr)>,
    ) -> &mut Self {
        let spec = DatasetSpec {
            shape: vec![data.len() as u64],
            data,
            attrs: attrs.into_iter().map(|(k, v)| (k.to_string(), v)).collect(),
            extendable: Some(chunk),
        };
        self.group_mut(group)
            .datasets
            .push((name.to_string(), spec));
        self
    }

    /// Writes the file to `path` atomically (see the type's documentation).
    pub fn write(mut self, path: &Path) -> std::io::Result<()> {
        let mut fb = FileBuilder::new();
        let root = self.groups.remove("").unwrap_or_default();
        for (k, v) in &root.attrs {
            fb.set_attr(k, v.to_hdf5());
        }
        for (name, ds) in &root.datasets {
            fill_dataset(fb.create_dataset(name), ds)?;
        }
        // Children of the root, each built with its own subtree.
        let tops: Vec<String> = self
            .groups
            .keys()
            .filter(|k| !k.contains('/'))
            .cloned()
            .collect();
        for top in tops {
            let g = build_group(fb.create_group(&top), &top, &mut self.groups)?;
            fb.add_group(g);
        }
        crate::files::write_atomically(path, |tmp| {
            fb.write(tmp)
                .map_err(|e| std::io::Error::other(format!("HDF5 write of {}: {e}", tmp.display())))
        })
    }
}

fn build_group(
    mut gb: GroupBuilder,
    path: &str,
    groups: &mut BTreeMap<String, GroupSpec>,
) -> std::io::Result<hdf5_pure::FinishedGroup> {
    let spec = groups.remove(path).unwrap_or_default();
    for (k, v) in &spec.attrs {
        gb.set_attr(k, v.to_hdf5());
    }
    for (name, ds) in &spec.datasets {
        fill_dataset(gb.create_dataset(name), ds)?;
    }
    let prefix = format!("{path}/");
    let children: Vec<String> = groups
        .keys()
        .filter(|k| k.starts_with(&prefix) && !k[prefix.len()..].contains('/'))
        .cloned()
        .collect();
    for child in children {
        let name = child[prefix.len()..].to_string();
        let g = build_group(gb.create_group(&name), &child, groups)?;
        gb.add_group(g);
    }
    Ok(gb.finish())
}

fn fill_dataset(db: &mut DatasetBuilder, ds: &DatasetSpec) -> std::io::Result<()> {
    match &ds.data {
        Data::F64(v) => db.with_f64_data(v),
        Data::U64(v) => db.with_u64_data(v),
        Data::U32(v) => db.with_u32_data(v),
        Data::U8(v) => db.with_u8_data(v),
        Data::Strings(v) => {
            let refs: Vec<&str> = v.iter().map(|s| s.as_str()).collect();
            db.with_strings(&refs)
                .map_err(|e| std::io::Error::other(e.to_string()))?
        }
    };
    db.with_shape(&ds.shape);
    if let Some(chunk) = ds.extendable {
        db.with_maxshape(&[hdf5_pure::MaxExtent::Unlimited])
            .with_chunks(&[chunk.max(1)]);
    }
    for (k, v) in &ds.attrs {
        db.set_attr(k, v.to_hdf5());
    }
    Ok(())
}

/// A read failure, with the file and the object it concerns.
#[derive(Debug, Clone, PartialEq)]
pub struct H5Error(pub String);

impl std::fmt::Display for H5Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for H5Error {}

/// Read access to an HDF5 file, by path inside the file.
pub struct H5Reader {
    file: hdf5_pure::File,
    path: PathBuf,
}

impl H5Reader {
    /// Opens `path`, telling a missing file from one that is not HDF5.
    pub fn open(path: &Path) -> Result<Self, H5Error> {
        let shown = path.display();
        // A FIFO would block the signature read below; a directory is no file.
        crate::files::regular_input(path).map_err(|e| H5Error(e.to_string()))?;
        match hdf5_pure::is_hdf5(path) {
            Ok(true) => {}
            Ok(false) => {
                return Err(H5Error(format!(
                    "{shown} is not an HDF5 file (no HDF5 signature)"
                )));
            }
            Err(e) => return Err(H5Error(format!("cannot read {shown}: {e}"))),
        }
        let file = hdf5_pure::File::open(path)
            .map_err(|e| H5Error(format!("cannot read HDF5 file {shown}: {e}")))?;
        Ok(H5Reader {
            file,
            path: path.to_path_buf(),
        })
    }

    fn err(&self, what: &str, e: impl std::fmt::Display) -> H5Error {
        H5Error(format!("{}: {what}: {e}", self.path.display()))
    }

    /// Every attribute of the group at `group` ("" for the root).
    pub fn attrs(
        &self,
        group: &str,
    ) -> Result<std::collections::HashMap<String, AttrValue>, H5Error> {
        let g = if group.trim_matches('/').is_empty() {
            self.file.root()
        } else {
            self.file
                .group(group)
                .map_err(|e| self.err(&format!("group /{group}"), e))?
        };
        g.attrs()
            .map_err(|e| self.err(&format!("attributes of /{group}"), e))
    }

    fn dataset(&self, path: &str) -> Result<hdf5_pure::Dataset, H5Error> {
        self.file
            .dataset(path)
            .map_err(|e| self.err(&format!("dataset /{path}"), e))
    }

    /// Shape of a dataset.
    pub fn shape(&self, path: &str) -> Result<Vec<usize>, H5Error> {
        let s = self
            .dataset(path)?
            .shape()
            .map_err(|e| self.err(&format!("shape of /{path}"), e))?;
        Ok(s.into_iter().map(|d| d as usize).collect())
    }

    /// A float dataset, flattened.
    pub fn f64s(&self, path: &str) -> Result<Vec<f64>, H5Error> {
        self.dataset(path)?
            .read_f64()
            .map_err(|e| self.err(&format!("reading /{path}"), e))
    }

    /// [`f64s`](Self::f64s) of a dataset that must hold floating-point numbers
    /// (coordinates, lengths): integers there are a file made wrongly, not values
    /// to convert.
    pub fn floats(&self, path: &str) -> Result<Vec<f64>, H5Error> {
        use hdf5_pure::DType;
        let dt = self
            .dataset(path)?
            .dtype()
            .map_err(|e| self.err(&format!("reading /{path}"), e))?;
        if !matches!(dt, DType::F32 | DType::F64) {
            return Err(H5Error(format!(
                "{}: /{path} holds {dt:?} values: expected floating-point numbers (f64)",
                self.path.display()
            )));
        }
        self.f64s(path)
    }

    /// Refuses a dataset of counts or ids that is not stored as integers in
    /// `0..=max`: the library's readers would turn -1 into 0 and 1.5 into 1.
    fn check_unsigned(&self, path: &str, max: u64) -> Result<(), H5Error> {
        use hdf5_pure::DType;
        let ds = self.dataset(path)?;
        let dt = ds
            .dtype()
            .map_err(|e| self.err(&format!("reading /{path}"), e))?;
        let (signed, bits) = match dt {
            DType::U8 => (false, 8),
            DType::U16 => (false, 16),
            DType::U32 => (false, 32),
            DType::U64 => (false, 64),
            DType::I8 | DType::I16 | DType::I32 | DType::I64 => (true, 64),
            other => {
                return Err(H5Error(format!(
                    "{}: /{path} holds {other:?} values: expected unsigned integers",
                    self.path.display()
                )));
            }
        };
        if signed {
            let v = ds
                .read_i64()
                .map_err(|e| self.err(&format!("reading /{path}"), e))?;
            if let Some(k) = v.iter().position(|&x| x < 0 || x as u64 > max) {
                return Err(H5Error(format!(
                    "{}: /{path}[{k}] = {} is not allowed: expected an integer in 0..={max}",
                    self.path.display(),
                    v[k]
                )));
            }
        } else if bits > 32 && max <= u32::MAX as u64 {
            let v = ds
                .read_u64()
                .map_err(|e| self.err(&format!("reading /{path}"), e))?;
            if let Some(k) = v.iter().position(|&x| x > max) {
                return Err(H5Error(format!(
                    "{}: /{path}[{k}] = {} is not allowed: expected an integer in 0..={max}",
                    self.path.display(),
                    v[k]
                )));
            }
        }
        Ok(())
    }

    /// A `u32` dataset, flattened (stored as integers that fit).
    pub fn u32s(&self, path: &str) -> Result<Vec<u32>, H5Error> {
        self.check_unsigned(path, u32::MAX as u64)?;
        self.dataset(path)?
            .read_u32()
            .map_err(|e| self.err(&format!("reading /{path}"), e))
    }

    /// A `u64` dataset, flattened (stored as non-negative integers).
    pub fn u64s(&self, path: &str) -> Result<Vec<u64>, H5Error> {
        self.check_unsigned(path, u64::MAX)?;
        self.dataset(path)?
            .read_u64()
            .map_err(|e| self.err(&format!("reading /{path}"), e))
    }

    /// Names of the subgroups of the group `path`, sorted.
    pub fn groups(&self, path: &str) -> Result<Vec<String>, H5Error> {
        let mut names = self
            .file
            .group(path)
            .and_then(|g| g.groups())
            .map_err(|e| self.err(&format!("listing /{path}"), e))?;
        names.sort();
        Ok(names)
    }

    /// Every attribute of the dataset at `path`.
    pub fn dataset_attrs(
        &self,
        path: &str,
    ) -> Result<std::collections::HashMap<String, AttrValue>, H5Error> {
        self.dataset(path)?
            .attrs()
            .map_err(|e| self.err(&format!("attributes of /{path}"), e))
    }

    /// The chunk length of the rank-1 chunked dataset at `path` (`None` when it is
    /// stored whole).
    pub fn chunk_len(&self, path: &str) -> Result<Option<u64>, H5Error> {
        let shape = self
            .dataset(path)?
            .chunk_shape()
            .map_err(|e| self.err(&format!("layout of /{path}"), e))?;
        Ok(shape.and_then(|s| s.first().copied()))
    }

    /// Names of the datasets in the group `path`, sorted.
    pub fn datasets(&self, path: &str) -> Result<Vec<String>, H5Error> {
        let mut names = self
            .file
            .group(path)
            .and_then(|g| g.datasets())
            .map_err(|e| self.err(&format!("listing /{path}"), e))?;
        names.sort();
        Ok(names)
    }

    /// Whether a dataset or group exists at `path`.
    pub fn exists(&self, path: &str) -> bool {
        self.file.dataset(path).is_ok() || self.file.group(path).is_ok()
    }

    /// A `u8` dataset, flattened.
    pub fn u8s(&self, path: &str) -> Result<Vec<u8>, H5Error> {
        self.check_unsigned(path, u8::MAX as u64)?;
        self.dataset(path)?
            .read_u8()
            .map_err(|e| self.err(&format!("reading /{path}"), e))
    }
}

/// Edits an existing file in place: stage groups, datasets, appends and deletions,
/// then [`commit`](Self::commit) them at once. A commit writes new bytes at the end
/// of the file and repoints the superblock last, so a process killed at any moment
/// leaves the file as of its last commit, which any HDF5 reader opens.
pub struct H5Editor {
    file: hdf5_pure::File,
    path: PathBuf,
}

impl H5Editor {
    /// Opens `path` for editing (exclusively: a second writer is refused).
    pub fn open(path: &Path) -> Result<Self, H5Error> {
        H5Reader::open(path)?;
        let file = hdf5_pure::File::open_rw(path)
            .map_err(|e| H5Error(format!("cannot open {} for writing: {e}", path.display())))?;
        Ok(H5Editor {
            file,
            path: path.to_path_buf(),
        })
    }

    fn err(&self, what: &str, e: impl std::fmt::Display) -> H5Error {
        H5Error(format!("{}: {what}: {e}", self.path.display()))
    }

    /// Stages a new group at `path` (its parent must exist or be staged).
    pub fn group(&self, path: &str) -> Result<(), H5Error> {
        self.file
            .root()
            .create_group(path)
            .map(|_| ())
            .map_err(|e| self.err(&format!("creating group /{path}"), e))
    }

    /// Stages a new dataset `path` of the given shape.
    pub fn dataset(
        &self,
        path: &str,
        data: Data,
        shape: &[usize],
        attrs: Vec<(&str, Attr)>,
    ) -> Result<(), H5Error> {
        let shape = shape.iter().map(|&d| d as u64).collect();
        self.create(path, data, shape, None, attrs)
    }

    /// Stages a new extendable (rank-1, unlimited) dataset `path`, stored in
    /// chunks of `chunk` values.
    pub fn series(
        &self,
        path: &str,
        data: Data,
        chunk: u64,
        attrs: Vec<(&str, Attr)>,
    ) -> Result<(), H5Error> {
        let shape = vec![data.len() as u64];
        self.create(path, data, shape, Some(chunk), attrs)
    }

    fn create(
        &self,
        path: &str,
        data: Data,
        shape: Vec<u64>,
        extendable: Option<u64>,
        attrs: Vec<(&str, Attr)>,
    ) -> Result<(), H5Error> {
        let spec = DatasetSpec {
            shape,
            extendable,
            data,
            attrs: attrs.into_iter().map(|(k, v)| (k.to_string(), v)).collect(),
        };
        let mut failed = None;
        self.file
            .root()
            .create_dataset(path, |b| {
                if let Err(e) = fill_dataset(b, &spec) {
                    failed = Some(e);
                }
            })
            .map_err(|e| self.err(&format!("creating /{path}"), e))?;
        match failed {
            Some(e) => Err(self.err(&format!("creating /{path}"), e)),
            None => Ok(()),
        }
    }

    /// Stages values appended to the extendable dataset `path`.
    pub fn append(&self, path: &str, data: &Data) -> Result<(), H5Error> {
        let mut ds = self
            .file
            .dataset(path)
            .map_err(|e| self.err(&format!("dataset /{path}"), e))?;
        ds.append_staged(|a| {
            match data {
                Data::F64(v) => a.append_f64(v),
                Data::U64(v) => a.append_u64(v),
                Data::U32(v) => a.append_u32(v),
                Data::U8(v) => a.append_u8(v),
                Data::Strings(_) => unreachable!("string series are not appended"),
            };
        })
        .map_err(|e| self.err(&format!("appending to /{path}"), e))
    }

    /// Stages an attribute on the group `group` ("" for the root).
    pub fn attr(&self, group: &str, name: &str, value: impl Into<Attr>) -> Result<(), H5Error> {
        let v = value.into().to_hdf5();
        let g = if group.trim_matches('/').is_empty() {
            self.file.root()
        } else {
            self.file
                .group(group)
                .map_err(|e| self.err(&format!("group /{group}"), e))?
        };
        g.set_attr(name, v)
            .map_err(|e| self.err(&format!("attribute {name} of /{group}"), e))
    }

    /// Stages the removal of the object at `path` (a group with its subtree).
    pub fn delete(&self, path: &str) -> Result<(), H5Error> {
        self.file
            .root()
            .delete(path)
            .map_err(|e| self.err(&format!("deleting /{path}"), e))
    }

    /// Whether an object exists at `path` (as of the last commit).
    pub fn exists(&self, path: &str) -> bool {
        self.file.dataset(path).is_ok() || self.file.group(path).is_ok()
    }

    /// Applies everything staged, atomically.
    pub fn commit(&self) -> Result<(), H5Error> {
        self.file.commit().map_err(|e| self.err("commit", e))
    }

    /// Commits and closes.
    pub fn close(self) -> Result<(), H5Error> {
        let path = self.path.clone();
        self.file
            .close()
            .map_err(|e| H5Error(format!("{}: closing: {e}", path.display())))
    }
}
