//! Lenient parsing of `fmuResourceLocation`: masters pass `file:///abs`, `file:/abs`,
//! `file://localhost/abs`, `file:////abs`, percent-encoded spaces and braces, raw
//! characters that a URI would have encoded (`#`, `?`, spaces, as when a master just
//! prepends "file://" to a path), or a plain path.

use percent_encoding::percent_decode_str;
use std::path::PathBuf;

/// The local directory a resource location names, or `None` if it names none (another
/// host, another scheme, an empty path).
pub fn resource_path(location: &str) -> Option<PathBuf> {
    let location = location.trim();
    if location.is_empty() {
        return None;
    }
    let is_file_uri = location
        .get(..5)
        .is_some_and(|scheme| scheme.eq_ignore_ascii_case("file:"));
    if !is_file_uri {
        return (!location.contains("://")).then(|| PathBuf::from(location));
    }
    let rest = &location[5..];
    let path = match rest.strip_prefix("//") {
        // An authority: only the local host can be read from a shared library.
        Some(authority_and_path) => match authority_and_path.strip_prefix("localhost") {
            Some(path) if path.is_empty() || path.starts_with('/') => path,
            Some(_) => return None,
            // `file://C:\dir`: a Windows path with "file://" prepended, not a host named C.
            None if authority_and_path.is_empty()
                || authority_and_path.starts_with('/')
                || is_drive(authority_and_path) =>
            {
                authority_and_path
            }
            None => return None,
        },
        None => rest,
    };
    let path = path.trim_start_matches('/');
    if path.is_empty() {
        return None;
    }
    // An encoded '/' stays part of a name rather than becoming a separator.
    let decoded = percent_decode_str(&path.replace("%2F", "%252F").replace("%2f", "%252f"))
        .decode_utf8_lossy()
        .into_owned();
    Some(PathBuf::from(if is_drive(&decoded) {
        decoded
    } else {
        format!("/{decoded}")
    }))
}

/// Whether `path` starts with a Windows drive, `C:`.
fn is_drive(path: &str) -> bool {
    let b = path.as_bytes();
    b.len() >= 2 && b[0].is_ascii_alphabetic() && b[1] == b':'
}

#[cfg(test)]
mod tests {
    use super::resource_path;
    use std::path::PathBuf;

    #[test]
    fn accepts_the_forms_masters_use() {
        let expected = Some(PathBuf::from("/tmp/my fmu {1}/resources"));
        for uri in [
            "file:///tmp/my%20fmu%20%7B1%7D/resources",
            "file:/tmp/my%20fmu%20%7B1%7D/resources",
            "file://localhost/tmp/my%20fmu%20%7B1%7D/resources",
            "file:////tmp/my%20fmu%20%7B1%7D/resources",
            "FILE:///tmp/my%20fmu%20%7B1%7D/resources",
            "file:///tmp/my fmu {1}/resources",
            "/tmp/my fmu {1}/resources",
        ] {
            assert_eq!(resource_path(uri), expected, "{uri}");
        }
        assert_eq!(
            resource_path("file:///tmp/a#b?c/resources"),
            Some(PathBuf::from("/tmp/a#b?c/resources"))
        );
        assert_eq!(resource_path("file:///tmp/a%2Fb"), Some(PathBuf::from("/tmp/a%2Fb")));
        assert_eq!(
            resource_path("file:///C:/fmus/resources"),
            Some(PathBuf::from("C:/fmus/resources"))
        );
        // A Windows path with "file://" merely prepended names drive C, not a host C.
        assert_eq!(
            resource_path("file://C:\\fmus\\resources"),
            Some(PathBuf::from("C:\\fmus\\resources"))
        );
        assert_eq!(
            resource_path("C:\\fmus\\resources\\"),
            Some(PathBuf::from("C:\\fmus\\resources\\"))
        );
    }

    #[test]
    fn refuses_what_names_no_local_directory() {
        for uri in [
            "",
            "file:",
            "file://",
            "file:///",
            "file://server/share/x",
            "file://localhostx/y",
            "http://example.com/x",
        ] {
            assert_eq!(resource_path(uri), None, "{uri}");
        }
    }
}
