//! Which files of a folder make stereo pairs, by the names that cameras and
//! other tools give them: `NNNN_left.png` / `NNNN_right.png` (what `planrun
//! camera grab` and `planrun render` write), `left_01.jpg` / `right_01.jpg`
//! and `left01.jpg` (OpenCV's samples), `Left-3.PNG`, or two subfolders
//! `left/` and `right/` holding images of one name. PNG and JPEG, in any
//! letter case. Pairs come in natural name order (`left_2` before
//! `left_10`), since `--supply-pair` counts in that order.

use crate::Error;
use std::cmp::Ordering;
use std::path::{Path, PathBuf};

const EXTENSIONS: [&str; 3] = ["png", "jpg", "jpeg"];

fn is_image(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

fn images(dir: &Path) -> Result<Vec<PathBuf>, Error> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::Camera {
        device: dir.display().to_string(),
        message: format!("cannot read the folder: {e}"),
    })?;
    Ok(entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && is_image(p))
        .collect())
}

/// The file name with its last "left" (any case) turned into "right" in the
/// same case, or None if the name has no "left".
fn right_name(left: &str) -> Option<String> {
    let at = left.to_ascii_lowercase().rfind("left")?;
    let word = &left[at..at + 4];
    let right = if word == "LEFT" {
        "RIGHT"
    } else if word.starts_with('L') {
        "Right"
    } else {
        "right"
    };
    Some(format!("{}{right}{}", &left[..at], &left[at + 4..]))
}

/// Orders names so that runs of digits compare as numbers.
fn natural(a: &str, b: &str) -> Ordering {
    let (mut x, mut y) = (a.as_bytes(), b.as_bytes());
    loop {
        match (x.first(), y.first()) {
            (None, None) => return a.cmp(b),
            (None, _) => return Ordering::Less,
            (_, None) => return Ordering::Greater,
            (Some(c), Some(d)) if c.is_ascii_digit() && d.is_ascii_digit() => {
                let n = x.iter().take_while(|c| c.is_ascii_digit()).count();
                let m = y.iter().take_while(|c| c.is_ascii_digit()).count();
                let (p, q) = (&x[..n], &y[..m]);
                let strip = |s: &[u8]| -> usize { s.iter().take_while(|&&c| c == b'0').count() };
                let (p, q) = (&p[strip(p)..], &q[strip(q)..]);
                let o = p.len().cmp(&q.len()).then(p.cmp(q));
                if o != Ordering::Equal {
                    return o;
                }
                x = &x[n..];
                y = &y[m..];
            }
            (Some(c), Some(d)) => {
                let o = c.to_ascii_lowercase().cmp(&d.to_ascii_lowercase());
                if o != Ordering::Equal {
                    return o;
                }
                x = &x[1..];
                y = &y[1..];
            }
        }
    }
}

fn name(p: &Path) -> &str {
    p.file_name().and_then(|n| n.to_str()).unwrap_or_default()
}

/// The stereo pairs of `dir` (left image, right image), in natural name
/// order. A left image without its right one is an error naming both.
pub fn find_pairs(dir: &Path) -> Result<Vec<(PathBuf, PathBuf)>, Error> {
    let err = |m: String| Error::Camera {
        device: dir.display().to_string(),
        message: m,
    };
    let files = images(dir)?;
    let mut pairs = Vec::new();
    for l in &files {
        let Some(r) = right_name(name(l)) else {
            continue;
        };
        let stem = Path::new(&r).file_stem().and_then(|s| s.to_str());
        // The right image may be written with another of the extensions.
        let partner = files.iter().find(|f| name(f) == r).or_else(|| {
            files
                .iter()
                .find(|f| f.file_stem().and_then(|s| s.to_str()) == stem)
        });
        match partner {
            Some(p) => pairs.push((l.clone(), p.clone())),
            None => {
                return Err(err(format!(
                    "{} has no matching right image ({} as PNG or JPEG)",
                    l.display(),
                    dir.join(&r).display()
                )));
            }
        }
    }
    if pairs.is_empty() {
        let (ld, rd) = (dir.join("left"), dir.join("right"));
        if ld.is_dir() && rd.is_dir() {
            let rights = images(&rd)?;
            for l in images(&ld)? {
                let Some(r) = rights.iter().find(|r| name(r) == name(&l)) else {
                    return Err(err(format!(
                        "{} has no image of the same name in {}",
                        l.display(),
                        rd.display()
                    )));
                };
                pairs.push((l, r.clone()));
            }
        }
    }
    pairs.sort_by(|a, b| natural(name(&a.0), name(&b.0)));
    if pairs.is_empty() {
        return Err(err("no pairs in it (PNG or JPEG images named like \
             0001_left.png and 0001_right.png, left_01.jpg and right_01.jpg, or \
             left/ and right/ subfolders with images of one name)"
            .into()));
    }
    Ok(pairs)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn folder(tag: &str, names: &[&str]) -> PathBuf {
        let d = std::env::temp_dir().join(format!("planrun-pairs-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        for n in names {
            let p = d.join(n);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, b"x").unwrap();
        }
        d
    }

    fn names(pairs: &[(PathBuf, PathBuf)], dir: &Path) -> Vec<(String, String)> {
        let rel = |p: &PathBuf| p.strip_prefix(dir).unwrap().display().to_string();
        pairs.iter().map(|(l, r)| (rel(l), rel(r))).collect()
    }

    #[test]
    fn the_names_cameras_and_tools_write_make_pairs_in_natural_order() {
        let d = folder(
            "names",
            &[
                "left_10.jpg",
                "right_10.jpg",
                "left_2.JPG",
                "right_2.JPG",
                "0003_left.png",
                "0003_right.png",
                "Left-4.jpeg",
                "Right-4.jpeg",
                "left5.png",
                "right5.jpg",
                "notes.txt",
                "right_99.jpg",
            ],
        );
        let got = names(&find_pairs(&d).unwrap(), &d);
        std::fs::remove_dir_all(&d).unwrap();
        let want = [
            ("0003_left.png", "0003_right.png"),
            ("Left-4.jpeg", "Right-4.jpeg"),
            ("left5.png", "right5.jpg"),
            ("left_2.JPG", "right_2.JPG"),
            ("left_10.jpg", "right_10.jpg"),
        ];
        let want: Vec<(String, String)> = want
            .iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect();
        assert_eq!(got, want);
    }

    #[test]
    fn left_and_right_subfolders_pair_by_name() {
        let d = folder(
            "sub",
            &["left/01.png", "right/01.png", "left/02.png", "right/02.png"],
        );
        let got = names(&find_pairs(&d).unwrap(), &d);
        std::fs::remove_dir_all(&d).unwrap();
        assert_eq!(
            got,
            [
                ("left/01.png".to_string(), "right/01.png".to_string()),
                ("left/02.png".to_string(), "right/02.png".to_string())
            ]
        );
    }

    #[test]
    fn a_left_image_without_its_right_one_is_named() {
        let d = folder("missing", &["left_01.jpg", "right_01.jpg", "left_02.jpg"]);
        let e = find_pairs(&d).unwrap_err().to_string();
        std::fs::remove_dir_all(&d).unwrap();
        assert!(
            e.contains("left_02.jpg") && e.contains("right_02.jpg"),
            "{e}"
        );
        let d = folder("none", &["a.png"]);
        let e = find_pairs(&d).unwrap_err().to_string();
        std::fs::remove_dir_all(&d).unwrap();
        assert!(e.contains("no pairs in it"), "{e}");
    }
}
