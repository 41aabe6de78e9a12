//! `.npz` archives as NumPy writes them: a zip of `.npy` files, one per array, stored uncompressed.
//!
//! `numpy.load("probes.npz")` reads what [`write_npz`] writes. Arrays are C-ordered (row-major: the
//! last index varies fastest). Writing goes through a temporary file in the same folder that is renamed
//! over the target, so a crash never leaves a torn archive. Reading checks names, dtypes and shapes and
//! reports a problem with the file's path, never a panic.

use std::fs::File;
use std::io::{BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

use npyz::WriterBuilder;
use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, ZipArchive, ZipWriter};

/// Why reading or writing an archive failed; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum NpzError {
    /// The file could not be opened, created, read, written or renamed.
    #[error("{path}: {source}")]
    Io {
        /// The archive.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a zip archive (or a torn one).
    #[error("{path}: not an .npz archive ({problem})")]
    NotNpz {
        /// The file.
        path: PathBuf,
        /// The zip reader's complaint.
        problem: String,
    },
    /// An array the reader needs is not in the archive.
    #[error(
        "{path}: no array `{name}`: not an archive written by intentions (or by another version)"
    )]
    Missing {
        /// The archive.
        path: PathBuf,
        /// The array's name.
        name: String,
    },
    /// An array is there but unusable: a bad `.npy` header, another dtype, another shape.
    #[error("{path}: array `{name}`: {problem}")]
    BadArray {
        /// The archive.
        path: PathBuf,
        /// The array's name.
        name: String,
        /// What is wrong with it.
        problem: String,
    },
}

/// The elements of one array to write.
#[derive(Debug, Clone, Copy)]
pub enum ArrayData<'a> {
    /// `float32` (`<f4`).
    F32(&'a [f32]),
    /// `float64` (`<f8`).
    F64(&'a [f64]),
    /// `uint8` (`|u1`).
    U8(&'a [u8]),
    /// `int64` (`<i8`).
    I64(&'a [i64]),
}

impl ArrayData<'_> {
    fn len(&self) -> usize {
        match self {
            ArrayData::F32(d) => d.len(),
            ArrayData::F64(d) => d.len(),
            ArrayData::U8(d) => d.len(),
            ArrayData::I64(d) => d.len(),
        }
    }
}

/// One array of an archive: its name (the key of `numpy.load(...)`), C-order shape and elements.
#[derive(Debug, Clone)]
pub struct NamedArray<'a> {
    /// The array's name (the key of `numpy.load(...)`, without `.npy`).
    pub name: &'a str,
    /// Its shape, C order (row-major); the product of the dimensions is the element count.
    pub shape: Vec<u64>,
    /// Its elements in C order.
    pub data: ArrayData<'a>,
}

/// An array read back: C-order shape and elements.
#[derive(Debug, Clone, PartialEq)]
pub struct Array<T> {
    /// The shape, C order.
    pub shape: Vec<u64>,
    /// The elements in C order (row-major): as many as the product of `shape`.
    pub data: Vec<T>,
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> NpzError + '_ {
    move |source| NpzError::Io {
        path: path.to_owned(),
        source,
    }
}

/// Writes `arrays` into the archive `path` atomically (temporary file, then rename).
pub fn write_npz(path: &Path, arrays: &[NamedArray<'_>]) -> Result<(), NpzError> {
    for a in arrays {
        let expected: u64 = a.shape.iter().product();
        assert_eq!(
            expected,
            a.data.len() as u64,
            "array {} does not match its shape {:?}",
            a.name,
            a.shape
        );
    }
    let tmp = common::fsutil::temp_beside(path);
    let result = write_archive(&tmp, arrays)
        .and_then(|()| std::fs::rename(&tmp, path).map_err(io_err(path)));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

fn write_archive(tmp: &Path, arrays: &[NamedArray<'_>]) -> Result<(), NpzError> {
    let file = File::create(tmp).map_err(io_err(tmp))?;
    let mut zip = ZipWriter::new(BufWriter::with_capacity(1 << 20, file));
    // Stored (numpy.savez does not compress either); large_file allows members beyond 4 GiB.
    let options = SimpleFileOptions::default()
        .compression_method(CompressionMethod::Stored)
        .large_file(true);
    let zip_err = |e: zip::result::ZipError| NpzError::Io {
        path: tmp.to_owned(),
        source: std::io::Error::other(e),
    };
    for a in arrays {
        zip.start_file(npyz::npz::file_name_from_array_name(a.name), options)
            .map_err(zip_err)?;
        match a.data {
            ArrayData::F32(d) => write_npy(&mut zip, &a.shape, d),
            ArrayData::F64(d) => write_npy(&mut zip, &a.shape, d),
            ArrayData::U8(d) => write_npy(&mut zip, &a.shape, d),
            ArrayData::I64(d) => write_npy(&mut zip, &a.shape, d),
        }
        .map_err(io_err(tmp))?;
    }
    let mut inner = zip.finish().map_err(zip_err)?;
    inner.flush().map_err(io_err(tmp))?;
    inner
        .into_inner()
        .map_err(|e| io_err(tmp)(e.into_error()))?
        .sync_all()
        .map_err(io_err(tmp))
}

fn write_npy<T, W>(w: &mut W, shape: &[u64], data: &[T]) -> std::io::Result<()>
where
    T: npyz::Serialize + npyz::AutoSerialize + Copy,
    W: Write,
{
    let mut writer = npyz::WriteOptions::new()
        .default_dtype()
        .shape(shape)
        .writer(w)
        .begin_nd()?;
    writer.extend(data.iter().copied())?;
    writer.finish()
}

/// An archive opened for reading.
#[derive(Debug)]
pub struct NpzFile {
    path: PathBuf,
    archive: ZipArchive<BufReader<File>>,
}

impl NpzFile {
    /// Opens the archive at `path`: an error when it cannot be read or is not a zip.
    pub fn open(path: &Path) -> Result<Self, NpzError> {
        let file = File::open(path).map_err(io_err(path))?;
        let archive = ZipArchive::new(BufReader::with_capacity(1 << 20, file)).map_err(|e| {
            NpzError::NotNpz {
                path: path.to_owned(),
                problem: e.to_string(),
            }
        })?;
        Ok(Self {
            path: path.to_owned(),
            archive,
        })
    }

    /// The archive's path (named in every error).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The names of the arrays in the archive.
    pub fn names(&self) -> Vec<String> {
        self.archive
            .file_names()
            .filter_map(|n| n.ok())
            .filter_map(|n| npyz::npz::array_name_from_file_name(&n).map(str::to_owned))
            .collect()
    }

    /// Reads array `name` as elements of type `T` (its dtype must be `T`'s, C order).
    pub fn read<T: npyz::Deserialize>(&mut self, name: &str) -> Result<Array<T>, NpzError> {
        let bad = |problem: String| NpzError::BadArray {
            path: self.path.clone(),
            name: name.to_owned(),
            problem,
        };
        let member = npyz::npz::file_name_from_array_name(name);
        let file = match self.archive.by_name(&member) {
            Ok(f) => f,
            Err(zip::result::ZipError::FileNotFound) => {
                return Err(NpzError::Missing {
                    path: self.path.clone(),
                    name: name.to_owned(),
                });
            }
            Err(e) => return Err(bad(e.to_string())),
        };
        let npy =
            npyz::NpyFile::new(file).map_err(|e| bad(format!("not a valid .npy member: {e}")))?;
        if npy.order() != npyz::Order::C {
            return Err(bad("Fortran-ordered; expected C order".into()));
        }
        let shape = npy.shape().to_vec();
        let dtype = npy.dtype().descr();
        let data = npy
            .into_vec::<T>()
            .map_err(|e| bad(format!("dtype {dtype}: {e}")))?;
        Ok(Array { shape, data })
    }

    /// Reads array `name` and checks its shape against `expected` (`None` = any length on that axis).
    pub fn read_shaped<T: npyz::Deserialize>(
        &mut self,
        name: &str,
        expected: &[Option<u64>],
    ) -> Result<Array<T>, NpzError> {
        let array = self.read::<T>(name)?;
        let fits = array.shape.len() == expected.len()
            && array
                .shape
                .iter()
                .zip(expected)
                .all(|(&s, e)| e.is_none_or(|e| e == s));
        if !fits {
            let want: Vec<String> = expected
                .iter()
                .map(|e| e.map_or("*".into(), |e| e.to_string()))
                .collect();
            return Err(NpzError::BadArray {
                path: self.path.clone(),
                name: name.to_owned(),
                problem: format!("shape {:?}, expected [{}]", array.shape, want.join(", ")),
            });
        }
        Ok(array)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("intentions-npz-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    #[test]
    fn arrays_of_every_dtype_survive_a_round_trip_with_their_shapes() {
        let path = temp("round.npz");
        let f: Vec<f32> = (0..24).map(|i| i as f32 * 0.5).collect();
        let d = vec![1.0f64, -2.5, f64::NAN];
        let u = vec![0u8, 1, 1, 0];
        write_npz(
            &path,
            &[
                NamedArray {
                    name: "f",
                    shape: vec![2, 3, 4],
                    data: ArrayData::F32(&f),
                },
                NamedArray {
                    name: "d",
                    shape: vec![3],
                    data: ArrayData::F64(&d),
                },
                NamedArray {
                    name: "u",
                    shape: vec![2, 2],
                    data: ArrayData::U8(&u),
                },
            ],
        )
        .unwrap();
        let mut npz = NpzFile::open(&path).unwrap();
        let mut names = npz.names();
        names.sort();
        assert_eq!(names, ["d", "f", "u"]);
        assert_eq!(
            npz.read::<f32>("f").unwrap(),
            Array {
                shape: vec![2, 3, 4],
                data: f
            }
        );
        let back = npz.read::<f64>("d").unwrap();
        assert_eq!(back.data[..2], d[..2]);
        assert!(back.data[2].is_nan());
        assert_eq!(
            npz.read_shaped::<u8>("u", &[Some(2), None]).unwrap().data,
            u
        );
        let _ = std::fs::remove_dir_all(path.parent().unwrap());
    }

    #[test]
    fn a_missing_array_a_wrong_dtype_a_wrong_shape_and_a_foreign_file_are_named_errors() {
        let path = temp("bad.npz");
        write_npz(
            &path,
            &[NamedArray {
                name: "x",
                shape: vec![2],
                data: ArrayData::F64(&[1.0, 2.0]),
            }],
        )
        .unwrap();
        let mut npz = NpzFile::open(&path).unwrap();
        let msg = |e: NpzError| e.to_string();
        assert!(msg(npz.read::<f64>("y").unwrap_err()).contains("no array `y`"));
        assert!(msg(npz.read::<f32>("x").unwrap_err()).contains("array `x`"));
        assert!(
            msg(npz.read_shaped::<f64>("x", &[Some(3)]).unwrap_err())
                .contains("shape [2], expected [3]")
        );
        let foreign = temp("foreign.npz");
        std::fs::write(&foreign, b"this is not a zip file at all").unwrap();
        let err = msg(NpzFile::open(&foreign).unwrap_err());
        assert!(
            err.contains("foreign.npz") && err.contains("not an .npz"),
            "{err}"
        );
        let _ = std::fs::remove_dir_all(path.parent().unwrap());
    }

    #[test]
    fn numpy_reads_the_archive_when_it_is_installed() {
        let has_numpy = |python: &&&str| {
            let check = std::process::Command::new(**python)
                .args(["-c", "import numpy"])
                .output();
            check.is_ok_and(|o| o.status.success())
        };
        let Some(python) = ["python3", "/usr/bin/python3"].iter().find(has_numpy) else {
            eprintln!("skipped: no python3 with numpy");
            return;
        };
        let path = temp("numpy.npz");
        let f: Vec<f32> = (0..6).map(|i| i as f32).collect();
        write_npz(
            &path,
            &[NamedArray {
                name: "a",
                shape: vec![2, 3],
                data: ArrayData::F32(&f),
            }],
        )
        .unwrap();
        let script = format!(
            "import numpy as np; z = np.load('{}'); a = z['a']; assert a.shape == (2, 3) and a.dtype == np.float32 \
             and a[1, 2] == 5.0, (a.shape, a.dtype)",
            path.display()
        );
        let out = std::process::Command::new(*python)
            .args(["-c", &script])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let _ = std::fs::remove_dir_all(path.parent().unwrap());
    }
}
