//! The fmuResourceLocation URI of fmi2Instantiate, as a path.

use std::path::PathBuf;

/// Parses an fmuResourceLocation URI (`file:///abs/path`, `file://localhost/abs/path`,
/// `file:/abs/path`, percent-encoded) into a path.
pub fn resource_path(uri: &str) -> Result<PathBuf, String> {
    let lower = uri.get(..5).map(|s| s.to_ascii_lowercase());
    if lower.as_deref() != Some("file:") {
        return Err(format!("{uri:?} is not a file: URI"));
    }
    let rest = &uri[5..];
    let path = if let Some(r) = rest.strip_prefix("//") {
        if r.starts_with('/') {
            r
        } else if r.len() >= 10 && r[..10].eq_ignore_ascii_case("localhost/") {
            &r[9..]
        } else {
            return Err(format!("{uri:?} names a remote host"));
        }
    } else {
        rest
    };
    if !path.starts_with('/') {
        return Err(format!("{uri:?} is not an absolute file URI"));
    }
    let b = path.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = b
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok());
            match hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
                Some(v) => {
                    out.push(v);
                    i += 3;
                }
                None => return Err(format!("{uri:?} has an invalid percent escape")),
            }
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStringExt;
        Ok(PathBuf::from(std::ffi::OsString::from_vec(out)))
    }
    #[cfg(not(unix))]
    {
        String::from_utf8(out)
            .map(PathBuf::from)
            .map_err(|_| format!("{uri:?} is not UTF-8"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resource_uris() {
        assert_eq!(
            resource_path("file:///a/b%20c").unwrap(),
            PathBuf::from("/a/b c")
        );
        assert_eq!(resource_path("file:/a/b").unwrap(), PathBuf::from("/a/b"));
        assert_eq!(
            resource_path("FILE://localhost/a").unwrap(),
            PathBuf::from("/a")
        );
        assert!(resource_path("http://x/a").is_err());
        assert!(resource_path("file://host/a").is_err());
        assert!(resource_path("file:///a%zz").is_err());
    }
}
