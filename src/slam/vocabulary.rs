//! The ORB vocabulary the core needs for relocalisation and loop closing: a user's file
//! (ORB-SLAM2's `ORBvoc.txt` or our binary format) or, when none is given (`-`), the small
//! vocabulary embedded in the program, so that a run needs no download.
//!
//! The embedded one (`third_party/vocabulary/`, see its README for what it was trained
//! on) has 10^4 words against ORBvoc's 10^6: enough to recognise places within one
//! sequence, while ORBvoc remains the better choice on real footage.

use std::path::{Path, PathBuf};

use cxx::UniquePtr;

use crate::bridge::vocab::ffi;

/// The vocabulary embedded in the program (binary format).
pub const EMBEDDED_VOCABULARY: &[u8] =
    include_bytes!("../../third_party/vocabulary/sfgslam_voc_k10_L4.bin");
/// What errors and messages call the embedded vocabulary.
pub const EMBEDDED_NAME: &str =
    "embedded vocabulary (third_party/vocabulary/sfgslam_voc_k10_L4.bin)";

#[derive(Debug, thiserror::Error)]
pub enum VocabularyError {
    #[error("{0}: vocabulary file not found")]
    NotFound(PathBuf),
    #[error("{path}: {message}")]
    Load { path: PathBuf, message: String },
}

/// A loaded vocabulary, handed to one [`crate::slam::System`].
pub struct Vocabulary {
    inner: UniquePtr<ffi::ORBVocabulary>,
    name: String,
}

impl Vocabulary {
    /// The embedded default.
    pub fn embedded() -> Result<Self, VocabularyError> {
        let inner =
            ffi::load_vocabulary_bytes(EMBEDDED_VOCABULARY, EMBEDDED_NAME).map_err(|e| {
                VocabularyError::Load {
                    path: PathBuf::from(EMBEDDED_NAME),
                    message: e.what().to_string(),
                }
            })?;
        Ok(Vocabulary {
            inner,
            name: EMBEDDED_NAME.to_string(),
        })
    }

    /// A text (DBoW2) or binary vocabulary file.
    pub fn load(path: &Path) -> Result<Self, VocabularyError> {
        if !path.is_file() {
            return Err(VocabularyError::NotFound(path.to_path_buf()));
        }
        let inner =
            ffi::load_vocabulary(&path.to_string_lossy()).map_err(|e| VocabularyError::Load {
                path: path.to_path_buf(),
                message: e.what().to_string(),
            })?;
        Ok(Vocabulary {
            inner,
            name: path.display().to_string(),
        })
    }

    /// ORB-SLAM2's first argument: a file, or `-` (and `None`) for the embedded one.
    pub fn from_arg(path: Option<&Path>) -> Result<Self, VocabularyError> {
        match path {
            Some(p) if p.as_os_str() != "-" => Self::load(p),
            _ => Self::embedded(),
        }
    }

    /// Number of words (leaves).
    pub fn words(&self) -> u64 {
        self.inner
            .as_ref()
            .map(|v| ffi::vocabulary_info(v).words)
            .unwrap_or(0)
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub(crate) fn into_inner(self) -> UniquePtr<ffi::ORBVocabulary> {
        self.inner
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_vocabulary_loads() {
        let v = Vocabulary::from_arg(Some(Path::new("-"))).unwrap();
        assert!(v.words() > 1000, "{} words", v.words());
    }

    #[test]
    fn missing_file_is_named() {
        let err = Vocabulary::from_arg(Some(Path::new("/nonexistent/ORBvoc.txt")))
            .err()
            .unwrap();
        assert!(err.to_string().contains("/nonexistent/ORBvoc.txt"), "{err}");
    }
}
