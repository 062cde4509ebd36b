//! The files the command-line tool writes: each one is written to a temporary name in its own
//! folder and renamed into place once complete, so that a failed write leaves no partial file.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// What a temporary file's name carries between the file's stem and its extension.
const PARTIAL_MARK: &str = "partial";

/// The temporary name `path` is written under: hidden, in the same folder (a rename within a
/// file system is atomic), unique to this process, with the same extension (the PNG encoder
/// picks the format from it).
pub fn partial_path(path: &Path) -> PathBuf {
    let stem = path
        .file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    let mut name = format!(".{stem}.{PARTIAL_MARK}-{}", std::process::id());
    if let Some(ext) = path.extension() {
        name.push('.');
        name.push_str(&ext.to_string_lossy());
    }
    path.with_file_name(name)
}

/// Write the file `path` with `write`, which writes whatever file it is given: to a temporary
/// name first, renamed to `path` on success and removed on failure.
pub fn write_file(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), String>,
) -> Result<(), String> {
    let partial = partial_path(path);
    let result = write(&partial).and_then(|()| {
        std::fs::rename(&partial, path).map_err(|e| format!("cannot write {}: {e}", path.display()))
    });
    if result.is_err() {
        // It may not exist (the write failed before creating it): nothing to report then.
        let _ = std::fs::remove_file(&partial);
    }
    result
}

/// Write the text file `path` through a buffered writer with `write`; the final flush is checked
/// (a buffered writer dropped unflushed loses its error).
pub fn write_text(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), String> {
    write_file(path, |partial| {
        let fail = |e: std::io::Error| format!("cannot write {}: {e}", path.display());
        let file = std::fs::File::create(partial).map_err(fail)?;
        let mut w = BufWriter::new(file);
        write(&mut w).map_err(fail)?;
        w.flush().map_err(fail)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn folder(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("pmpc-out-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn entries(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_complete_write_lands_under_its_name_only() {
        let dir = folder("ok");
        let p = dir.join("a.csv");
        write_text(&p, |w| writeln!(w, "x,y")).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "x,y\n");
        assert_eq!(entries(&dir), ["a.csv"]);
        assert_eq!(partial_path(&p).extension().unwrap(), "csv");
    }

    #[test]
    fn a_failed_write_leaves_nothing_behind() {
        let dir = folder("fail");
        let p = dir.join("b.png");
        std::fs::write(&p, "old").unwrap();
        let e = write_file(&p, |partial| {
            std::fs::write(partial, "half").unwrap();
            Err("plotting failed: test".into())
        })
        .unwrap_err();
        assert_eq!(e, "plotting failed: test");
        // The old file is untouched and no temporary file is left.
        assert_eq!(entries(&dir), ["b.png"]);
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "old");
        let e = write_text(&p, |w| {
            writeln!(w, "first")?;
            Err(std::io::Error::other("disk gone"))
        })
        .unwrap_err();
        assert!(e.contains("disk gone") && e.contains("b.png"), "{e}");
        assert_eq!(entries(&dir), ["b.png"]);
    }

    #[test]
    fn a_folder_that_cannot_be_written_is_an_error() {
        let dir = folder("file");
        let file = dir.join("regular");
        std::fs::write(&file, "").unwrap();
        let e = write_text(&file.join("c.csv"), |w| writeln!(w, "x")).unwrap_err();
        assert!(e.contains("cannot write") && e.contains("c.csv"), "{e}");
    }
}
