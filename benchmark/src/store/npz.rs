//! `omrl dataset export --npz`: one NumPy `.npz` archive per task (uncompressed, `np.load`-able
//! without pickle), with the same column names as the safetensors files.

use std::io::{Cursor, Write};

use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, DateTime, ZipWriter};

use super::TaskData;

/// One `.npy` (format 1.0) file: header for `descr` (numpy dtype string) and `shape`, then `data`.
pub fn npy_bytes(descr: &str, shape: &[usize], data: &[u8]) -> Vec<u8> {
    let dims = match shape {
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(usize::to_string).collect::<Vec<_>>().join(", ")),
    };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {dims}, }}");
    // magic (6) + version (2) + header length (2) + header, padded with spaces to 64 bytes, ending in '\n'.
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat(unpadded.next_multiple_of(64) - unpadded));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + data.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

/// The `.npz` bytes of one task. Deterministic (fixed timestamps, stored entries).
pub fn task_npz(data: &TaskData) -> Vec<u8> {
    let mut zip = ZipWriter::new(Cursor::new(Vec::new()));
    let options = SimpleFileOptions::default()
        .compression_method(CompressionMethod::Stored)
        .last_modified_time(DateTime::default())
        .large_file(true);
    for c in data.columns() {
        zip.start_file(format!("{}.npy", c.name), options).expect("in-memory zip");
        zip.write_all(&npy_bytes(c.kind.numpy_descr(), &c.shape, &c.bytes)).expect("in-memory zip");
    }
    zip.finish().expect("in-memory zip").into_inner()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_header_is_aligned_and_well_formed() {
        let b = npy_bytes("<f4", &[3, 2], &[0u8; 24]);
        assert_eq!(&b[..8], b"\x93NUMPY\x01\x00");
        let hlen = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        let header = std::str::from_utf8(&b[10..10 + hlen]).unwrap();
        assert!(header.starts_with("{'descr': '<f4', 'fortran_order': False, 'shape': (3, 2), }"));
        assert!(header.ends_with('\n'));
        assert_eq!(b.len(), 10 + hlen + 24);
        let one = npy_bytes("|b1", &[5], &[0u8; 5]);
        assert!(std::str::from_utf8(&one[10..74]).unwrap().contains("'shape': (5,)"));
    }

    #[test]
    fn npz_lists_every_column_and_is_deterministic() {
        let d = super::super::task_data::tests::sample(true);
        let bytes = task_npz(&d);
        assert_eq!(bytes, task_npz(&d));
        let mut archive = zip::ZipArchive::new(Cursor::new(bytes)).unwrap();
        let mut names: Vec<String> = archive.file_names().map(|n| n.unwrap().into_owned()).collect();
        names.sort();
        assert_eq!(names.len(), 10);
        assert!(names.contains(&"dense_rewards.npy".to_owned()));
        let mut f = archive.by_name("rewards.npy").unwrap();
        let mut buf = Vec::new();
        std::io::Read::read_to_end(&mut f, &mut buf).unwrap();
        let hlen = u16::from_le_bytes([buf[8], buf[9]]) as usize;
        let first = f32::from_le_bytes(buf[10 + hlen..14 + hlen].try_into().unwrap());
        assert_eq!(first, d.rewards[0]);
    }
}
