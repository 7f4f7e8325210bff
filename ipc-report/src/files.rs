//! Writing a report's files all or nothing.

use std::path::{Path, PathBuf};

/// A file of a report that could not be written; nothing was replaced.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    #[error("cannot create {}: {source}", .path.display())]
    CreateDir { path: PathBuf, source: std::io::Error },
    #[error("cannot write {}: {source}", .path.display())]
    Write { path: PathBuf, source: std::io::Error },
    #[error("cannot move {} into place: {source}", .path.display())]
    Rename { path: PathBuf, source: std::io::Error },
}

/// Write every `(name, content)` to a temporary name in `dir` first, and rename them into place
/// only when all were written. On failure the temporary files are removed and no existing output
/// is replaced (a rename failing half-way leaves the files renamed so far, each complete).
pub fn write_files(dir: &Path, files: &[(String, String)]) -> Result<(), WriteError> {
    std::fs::create_dir_all(dir).map_err(|source| WriteError::CreateDir { path: dir.to_path_buf(), source })?;
    let mut staged: Vec<(PathBuf, PathBuf)> = Vec::new();
    let cleanup = |staged: &[(PathBuf, PathBuf)]| {
        for (tmp, _) in staged {
            let _ = std::fs::remove_file(tmp);
        }
    };
    for (name, content) in files {
        let tmp = dir.join(format!(".{name}.partial"));
        staged.push((tmp.clone(), dir.join(name)));
        if let Err(source) = std::fs::write(&tmp, content.as_bytes()) {
            cleanup(&staged);
            return Err(WriteError::Write { path: tmp, source });
        }
    }
    for (i, (tmp, dst)) in staged.iter().enumerate() {
        if let Err(source) = std::fs::rename(tmp, dst) {
            cleanup(&staged[i..]);
            return Err(WriteError::Rename { path: dst.clone(), source });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_files_or_none() {
        let dir = std::env::temp_dir().join(format!("ipc-report-files-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        write_files(&dir, &[("a.txt".into(), "1".into()), ("b.txt".into(), "2".into())]).unwrap();
        assert_eq!(std::fs::read_to_string(dir.join("b.txt")).unwrap(), "2");
        // A name that cannot be written (a directory of that name exists): nothing replaced.
        std::fs::create_dir_all(dir.join(".c.txt.partial")).unwrap();
        let e = write_files(&dir, &[("a.txt".into(), "new".into()), ("c.txt".into(), "3".into())]).unwrap_err();
        assert!(e.to_string().contains("c.txt"), "{e}");
        assert_eq!(std::fs::read_to_string(dir.join("a.txt")).unwrap(), "1");
        assert!(!dir.join(".a.txt.partial").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
