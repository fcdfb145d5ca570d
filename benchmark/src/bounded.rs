//! Bounded reads (docs/robustness.md §Reads): a file is read only after it is known to be a
//! regular file no larger than what it may be, so a FIFO, a device, a symlink to `/dev/zero` or
//! a file grown to gigabytes is refused at once, naming the file, instead of hanging the command
//! or filling the memory.

use std::fs::{self, File};
use std::io::{self, Read};
use std::path::Path;

/// The most bytes a JSON or TOML file omrl reads may have (manifests, run descriptions,
/// records, profiles): a thousand times what the largest one written so far holds.
pub const MAX_TEXT_BYTES: u64 = 64 << 20;

fn refuse(what: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, what)
}

/// What kind of non-regular file `meta` describes.
fn kind(meta: &fs::Metadata) -> &'static str {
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
    if meta.is_dir() { "a directory" } else { "not a regular file" }
}

/// Reads `path` (following symlinks) if it is a regular file of at most `max` bytes; the bytes
/// read are capped at `max` too, so a file that grows while it is read is refused as well.
pub fn read(path: &Path, max: u64) -> io::Result<Vec<u8>> {
    let meta = fs::metadata(path)?;
    if !meta.is_file() {
        return Err(refuse(format!("is {}, not a regular file", kind(&meta))));
    }
    if meta.len() > max {
        return Err(refuse(format!("has {} bytes, more than the {max} such a file may have", meta.len())));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    File::open(path)?.take(max + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max {
        return Err(refuse(format!("grew past {max} bytes while it was read")));
    }
    Ok(bytes)
}

/// [`read`] as UTF-8 text, capped at [`MAX_TEXT_BYTES`].
pub fn read_text(path: &Path) -> io::Result<String> {
    String::from_utf8(read(path, MAX_TEXT_BYTES)?).map_err(|e| refuse(format!("is not UTF-8 text: {e}")))
}

/// [`read`] for a file that must lie inside `dir`: a symlink is followed only if its target
/// stays inside `dir` (a store's files do not point elsewhere).
pub fn read_inside(dir: &Path, path: &Path, max: u64) -> io::Result<Vec<u8>> {
    if fs::symlink_metadata(path)?.file_type().is_symlink() {
        let (target, root) = (fs::canonicalize(path)?, fs::canonicalize(dir)?);
        if !target.starts_with(&root) {
            return Err(refuse(format!("is a symlink to {}, outside {}", target.display(), root.display())));
        }
    }
    read(path, max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_small_regular_files_and_refuses_the_rest() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("a.json");
        fs::write(&file, b"{}").unwrap();
        assert_eq!(read(&file, 2).unwrap(), b"{}");
        assert!(read(&file, 1).unwrap_err().to_string().contains("more than the 1"));
        assert!(read(dir.path(), 10).unwrap_err().to_string().contains("a directory"));
        assert_eq!(read_text(&file).unwrap(), "{}");
        fs::write(&file, [0xff, 0xfe]).unwrap();
        assert!(read_text(&file).unwrap_err().to_string().contains("UTF-8"));
    }

    #[cfg(unix)]
    #[test]
    fn refuses_devices_fifos_and_symlinks_out_of_the_directory() {
        let dir = tempfile::tempdir().unwrap();
        let zero = dir.path().join("zero");
        std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
        assert!(read(&zero, 10).unwrap_err().to_string().contains("a device"));
        assert!(read_inside(dir.path(), &zero, 10).unwrap_err().to_string().contains("outside"));
        let fifo = dir.path().join("fifo");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        assert!(read(&fifo, 10).unwrap_err().to_string().contains("a FIFO"));
        let inside = dir.path().join("b");
        fs::write(dir.path().join("a"), b"x").unwrap();
        std::os::unix::fs::symlink(dir.path().join("a"), &inside).unwrap();
        assert_eq!(read_inside(dir.path(), &inside, 10).unwrap(), b"x");
    }
}
