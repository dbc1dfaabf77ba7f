//! The text of a URDF file, before any XML is read: its encoding from its byte-order mark or
//! its XML declaration (UTF-8, UTF-16, ISO-8859-1), and a byte that fits none located.

use std::path::Path;

use crate::urdf::UrdfError;

/// The text of a URDF file: UTF-8 or UTF-16 by its byte-order mark ([`kle3_core::text`]), or
/// ISO-8859-1 (Latin-1) when its XML declaration says so (`encoding="ISO-8859-1"`); a byte that
/// is neither is located. Other declared encodings are refused by name.
pub fn read_urdf_text(path: &Path) -> Result<String, UrdfError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| UrdfError::Io {
        file: file.clone(),
        message: e.to_string(),
    })?;
    let declared = declared_encoding(&bytes);
    match declared.map(str::to_ascii_lowercase).as_deref() {
        None | Some("utf-8" | "utf8" | "utf-16" | "utf16" | "us-ascii" | "ascii") => {}
        // Each byte is its code point.
        Some("iso-8859-1" | "latin-1" | "latin1" | "iso_8859-1" | "l1") => {
            return Ok(bytes.iter().map(|&b| char::from(b)).collect())
        }
        Some(_) => {
            return Err(UrdfError::Encoding {
                message: format!(
                    "{file}:1: <?xml encoding=\"{}\">: not supported; expected UTF-8, UTF-16 \
                     or ISO-8859-1",
                    declared.unwrap_or_default()
                ),
            })
        }
    }
    kle3_core::text::decode_text(bytes).map_err(|e| UrdfError::Encoding {
        message: e
            .with_hint(
                "; a Latin-1 file declares it: <?xml version=\"1.0\" encoding=\"ISO-8859-1\"?>",
            )
            .located(&file),
    })
}

/// The `encoding` of an XML declaration at the start of `bytes` (ASCII-compatible files only:
/// a UTF-16 file's declaration is in two-byte units, and its byte-order mark decides).
fn declared_encoding(bytes: &[u8]) -> Option<&str> {
    let bytes = bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(bytes);
    let head = bytes.strip_prefix(b"<?xml")?;
    let end = head.windows(2).position(|w| w == b"?>")?;
    let decl = std::str::from_utf8(&head[..end]).ok()?;
    let rest = &decl[decl.find("encoding")? + "encoding".len()..];
    let rest = rest.trim_start().strip_prefix('=')?.trim_start();
    let quote = rest.chars().next().filter(|c| *c == '"' || *c == '\'')?;
    let rest = &rest[1..];
    Some(&rest[..rest.find(quote)?])
}
