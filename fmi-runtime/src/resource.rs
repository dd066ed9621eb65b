//! Lenient parsing of `fmuResourceLocation`: masters pass `file:///abs`, `file:/abs`,
//! `file://localhost/abs`, `file:////abs`, percent-encoded spaces and braces, or a plain
//! path.

use std::path::PathBuf;
use url::Url;

/// The local directory a resource location names, or `None` if it names none.
pub fn resource_path(location: &str) -> Option<PathBuf> {
    let location = location.trim();
    if location.is_empty() {
        return None;
    }
    if let Some(rest) = location.strip_prefix("file:") {
        // Collapse any number of leading slashes to one; `file://localhost/` names the
        // local host, which is the only host a shared library can read from.
        let rest = rest.strip_prefix("//localhost").unwrap_or(rest);
        let path_part = format!("/{}", rest.trim_start_matches('/'));
        if let Ok(url) = Url::parse(&format!("file://{path_part}")) {
            if let Ok(path) = url.to_file_path() {
                return Some(path);
            }
        }
        return Some(PathBuf::from(path_part));
    }
    if location.contains("://") {
        return None;
    }
    Some(PathBuf::from(location))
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
            "file:///tmp/my fmu {1}/resources",
            "/tmp/my fmu {1}/resources",
        ] {
            assert_eq!(resource_path(uri), expected, "{uri}");
        }
        assert_eq!(resource_path(""), None);
        assert_eq!(resource_path("http://example.com/x"), None);
    }
}
