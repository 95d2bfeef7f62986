//! Reads the binary trajectory files vot-toolkit 0.9.0 writes (`<seq>_001.bin`): little-endian, an
//! `i16` format version (1) and a `u32` region count, then per region a `u8` kind and its fields.
//!
//! Kinds: 0 special (`u32` code), 1 rectangle (4 × `f32`), 2 polygon (`u16` n, 2n × `f32`),
//! 3 mask (`i16` x, y, `u16` w, h, n, n × `u16` runs; refused, as masks are in text files),
//! 4 point (refused: not a region rotrack scores). A coordinate that is NaN makes the region
//! [`Region::UNKNOWN`], as in text files; any other malformed content is an error naming the entry.

use super::dataset::DatasetError;
use super::region::Region;
use crate::geometry::{Point, Rect};
use std::path::Path;

/// The only format version the toolkit writes.
pub const VERSION: i16 = 1;

/// Reads and parses a binary trajectory file.
pub fn read(path: &Path) -> Result<Vec<Region>, DatasetError> {
    let bytes = std::fs::read(path).map_err(|source| DatasetError::Io {
        path: path.display().to_string(),
        source,
    })?;
    parse(&bytes).map_err(|reason| DatasetError::Invalid {
        path: path.display().to_string(),
        reason: format!("binary trajectory: {reason}"),
    })
}

/// Parses a whole binary trajectory; bytes after the last region are an error.
pub fn parse(bytes: &[u8]) -> Result<Vec<Region>, String> {
    let mut c = Cursor { bytes, at: 0 };
    let version = i16::from_le_bytes(c.array("the header")?);
    if version != VERSION {
        return Err(format!("format version {version}, expected {VERSION}"));
    }
    let count = u32::from_le_bytes(c.array("the header")?) as usize;
    // Every entry takes at least 5 bytes: a count beyond what the file holds is truncation.
    let mut regions = Vec::with_capacity(count.min(c.left() / 5));
    for i in 0..count {
        let r = entry(&mut c).map_err(|e| format!("region {} of {count}: {e}", i + 1))?;
        regions.push(r);
    }
    if c.left() > 0 {
        return Err(format!(
            "{} bytes after the last of {count} regions",
            c.left()
        ));
    }
    Ok(regions)
}

struct Cursor<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Cursor<'_> {
    fn left(&self) -> usize {
        self.bytes.len() - self.at
    }

    fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N], String> {
        let end = self.at + N;
        let got = self.bytes.get(self.at..end).ok_or_else(|| {
            format!(
                "truncated in {what} (needs {N} bytes, {} left)",
                self.left()
            )
        })?;
        self.at = end;
        got.try_into()
            .map_err(|_| "internal slice length".to_string())
    }

    fn u16(&mut self, what: &str) -> Result<u16, String> {
        Ok(u16::from_le_bytes(self.array(what)?))
    }

    fn f32s(&mut self, n: usize, what: &str) -> Result<Vec<f64>, String> {
        (0..n)
            .map(|_| Ok(f32::from_le_bytes(self.array(what)?) as f64))
            .collect()
    }
}

fn entry(c: &mut Cursor) -> Result<Region, String> {
    let [kind] = c.array::<1>("the region kind")?;
    match kind {
        0 => {
            let code = u32::from_le_bytes(c.array("a special code")?);
            i32::try_from(code)
                .map(Region::Special)
                .map_err(|_| format!("special code {code} is out of range"))
        }
        1 => {
            let v = c.f32s(4, "a rectangle")?;
            shape(&v, || Region::Rect(Rect::new(v[0], v[1], v[2], v[3])))
        }
        2 => {
            let n = c.u16("a polygon's point count")? as usize;
            if n < 3 {
                return Err(format!("polygon with {n} points (at least 3 needed)"));
            }
            let v = c.f32s(2 * n, "a polygon")?;
            shape(&v, || {
                Region::Polygon(v.chunks(2).map(|p| Point::new(p[0], p[1])).collect())
            })
        }
        3 => Err("mask regions are not supported".into()),
        4 => Err("point regions are not supported".into()),
        k => Err(format!("unknown region kind {k}")),
    }
}

/// The region of finite coordinates `v`; any NaN gives [`Region::UNKNOWN`], an infinity an error.
fn shape(v: &[f64], make: impl FnOnce() -> Region) -> Result<Region, String> {
    if v.iter().any(|x| x.is_nan()) {
        Ok(Region::Special(Region::UNKNOWN))
    } else if v.iter().any(|x| x.is_infinite()) {
        Err("infinite coordinate".into())
    } else {
        Ok(make())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file with `count` in the header and the given entry bytes.
    fn file(count: u32, entries: &[Vec<u8>]) -> Vec<u8> {
        let mut b = VERSION.to_le_bytes().to_vec();
        b.extend(count.to_le_bytes());
        for e in entries {
            b.extend(e);
        }
        b
    }

    fn special(code: u32) -> Vec<u8> {
        let mut b = vec![0u8];
        b.extend(code.to_le_bytes());
        b
    }

    fn floats(kind: u8, n: Option<u16>, v: &[f32]) -> Vec<u8> {
        let mut b = vec![kind];
        if let Some(n) = n {
            b.extend(n.to_le_bytes());
        }
        for x in v {
            b.extend(x.to_le_bytes());
        }
        b
    }

    #[test]
    fn reads_specials_rectangles_and_polygons() {
        let poly = [1.0f32, 2.0, 11.0, 2.0, 11.0, 7.5, 1.0, 7.5];
        let b = file(
            4,
            &[
                special(1),
                floats(1, None, &[10.0, 20.0, 30.5, 40.25]),
                floats(2, Some(4), &poly),
                floats(1, None, &[f32::NAN, 0.0, 1.0, 1.0]),
            ],
        );
        let r = parse(&b).unwrap();
        assert_eq!(r[0], Region::Special(1));
        assert_eq!(r[1], Region::Rect(Rect::new(10.0, 20.0, 30.5, 40.25)));
        let Region::Polygon(p) = &r[2] else {
            panic!("{:?}", r[2])
        };
        assert_eq!(p.len(), 4);
        assert_eq!((p[2].x, p[2].y), (11.0, 7.5));
        assert_eq!(r[3], Region::Special(Region::UNKNOWN));
        assert_eq!(parse(&file(0, &[])).unwrap(), Vec::<Region>::new());
    }

    #[test]
    fn truncated_and_malformed_files_are_errors() {
        let whole = file(2, &[special(1), floats(1, None, &[1.0, 2.0, 3.0, 4.0])]);
        for cut in 0..whole.len() {
            let e = parse(&whole[..cut]).unwrap_err();
            assert!(e.contains("truncated"), "cut at {cut}: {e}");
        }
        let e = parse(&whole[..whole.len() - 3]).unwrap_err();
        assert!(
            e.starts_with("region 2 of 2: truncated in a rectangle"),
            "{e}"
        );
        // The count claims more regions than there are.
        let e = parse(&file(3, &[special(1)])).unwrap_err();
        assert!(e.contains("region 2 of 3: truncated"), "{e}");
        let mut extra = whole.clone();
        extra.push(0);
        assert_eq!(
            parse(&extra).unwrap_err(),
            "1 bytes after the last of 2 regions"
        );
        let mut v2 = whole.clone();
        v2[0] = 2;
        assert_eq!(parse(&v2).unwrap_err(), "format version 2, expected 1");
        let cases = [
            (vec![9u8], "unknown region kind 9"),
            (
                floats(4, None, &[1.0, 2.0]),
                "point regions are not supported",
            ),
            (vec![3u8, 0, 0, 0, 0, 1, 0, 1, 0, 0, 0], "mask regions"),
            (floats(2, Some(2), &[0.0; 4]), "polygon with 2 points"),
            (floats(1, None, &[0.0, f32::INFINITY, 1.0, 1.0]), "infinite"),
            (special(u32::MAX), "out of range"),
        ];
        for (entry, needle) in cases {
            let e = parse(&file(1, &[entry])).unwrap_err();
            assert!(e.contains(needle), "{needle}: {e}");
        }
    }

    #[test]
    fn read_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s_001.bin");
        std::fs::write(&p, &file(1, &[])[..]).unwrap();
        let e = read(&p).unwrap_err().to_string();
        assert!(e.contains("s_001.bin") && e.contains("truncated"), "{e}");
    }
}
