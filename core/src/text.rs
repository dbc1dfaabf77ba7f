//! Text files as kle3's loaders read them (experiment and robot-config TOML, URDF, JSON, CSV):
//! UTF-8, a leading byte-order mark dropped; UTF-16 when it starts with its byte-order mark (as
//! Windows editors save "Unicode" text). A byte that is not UTF-8 is located by line and column
//! instead of failing as "stream did not contain valid UTF-8".

use std::path::Path;

/// Why a text file could not be read. Displayed without the file's name (the caller's error
/// names it).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TextError {
    /// The file could not be read at all.
    #[error("cannot read: {0}")]
    Io(String),
    /// A byte that is not UTF-8, at its 1-based line and column (in characters; the location is
    /// not in the message: [`TextError::located`] puts it before the message).
    #[error("byte 0x{byte:02x} is not UTF-8; expected a UTF-8 text file{hint}")]
    NotUtf8 {
        line: usize,
        column: usize,
        byte: u8,
        /// What else the format allows (empty, or a sentence beginning with "; ").
        hint: &'static str,
    },
    /// A UTF-16 file (by its byte-order mark) with an odd length or an unpaired surrogate.
    #[error("starts with a UTF-16 byte-order mark but is not valid UTF-16{0}")]
    NotUtf16(&'static str),
}

impl TextError {
    /// The line and column of a [`TextError::NotUtf8`] (1-based).
    pub fn location(&self) -> Option<(usize, usize)> {
        match self {
            TextError::NotUtf8 { line, column, .. } => Some((*line, *column)),
            _ => None,
        }
    }

    /// The message after `file:line:column: ` (or `file: `), as the loaders report it.
    pub fn located(&self, file: &str) -> String {
        match self.location() {
            Some((line, column)) => format!("{file}:{line}:{column}: {self}"),
            None => format!("{file}: {self}"),
        }
    }

    /// The message for an error that already names the file: "line L, column C: …" for a byte
    /// that is not UTF-8, the operating system's own message for an I/O error.
    pub fn placed(&self) -> String {
        match (self, self.location()) {
            (TextError::Io(m), _) => m.clone(),
            (_, Some((line, column))) => format!("line {line}, column {column}: {self}"),
            (_, None) => self.to_string(),
        }
    }

    /// The same error with `hint` ("; …": what else the format allows) after a
    /// [`TextError::NotUtf8`]'s message.
    pub fn with_hint(self, hint: &'static str) -> Self {
        match self {
            TextError::NotUtf8 {
                line, column, byte, ..
            } => TextError::NotUtf8 {
                line,
                column,
                byte,
                hint,
            },
            other => other,
        }
    }
}

/// The text of `path` ([`decode_text`]).
pub fn read_text(path: &Path) -> Result<String, TextError> {
    let bytes = std::fs::read(path).map_err(|e| TextError::Io(e.to_string()))?;
    decode_text(bytes)
}

/// `bytes` as text: UTF-8 without its byte-order mark, or UTF-16 (little or big endian) after
/// its byte-order mark; otherwise the first byte that is not UTF-8, located.
pub fn decode_text(bytes: Vec<u8>) -> Result<String, TextError> {
    if let Some(text) = decode_utf16(&bytes) {
        return text;
    }
    let mut text = String::from_utf8(bytes)
        .map_err(|e| not_utf8(e.as_bytes(), e.utf8_error().valid_up_to()))?;
    if text.starts_with('\u{feff}') {
        text.drain(..'\u{feff}'.len_utf8());
    }
    Ok(text)
}

/// A [`TextError::NotUtf8`] for the invalid byte `bytes[at]` (`bytes[..at]` is UTF-8).
fn not_utf8(bytes: &[u8], at: usize) -> TextError {
    let good = std::str::from_utf8(&bytes[..at]).unwrap_or_default();
    let line = good.matches('\n').count() + 1;
    let column = good.rsplit('\n').next().unwrap_or_default().chars().count() + 1;
    TextError::NotUtf8 {
        line,
        column,
        byte: bytes.get(at).copied().unwrap_or(0),
        hint: "",
    }
}

/// UTF-16 after a byte-order mark (FF FE little endian, FE FF big endian), the mark dropped;
/// `None` without one.
fn decode_utf16(bytes: &[u8]) -> Option<Result<String, TextError>> {
    let little = match bytes {
        [0xff, 0xfe, ..] => true,
        [0xfe, 0xff, ..] => false,
        _ => return None,
    };
    let body = &bytes[2..];
    if !body.len().is_multiple_of(2) {
        return Some(Err(TextError::NotUtf16(" (an odd number of bytes)")));
    }
    let units = body.chunks_exact(2).map(|p| match little {
        true => u16::from_le_bytes([p[0], p[1]]),
        false => u16::from_be_bytes([p[0], p[1]]),
    });
    Some(
        char::decode_utf16(units)
            .collect::<Result<String, _>>()
            .map_err(|_| TextError::NotUtf16(" (an unpaired surrogate)")),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_byte_that_is_not_utf8_is_located_by_line_and_column() {
        let e = decode_text(b"a = 1\nname = \"ab\xffc\"\n".to_vec()).unwrap_err();
        assert_eq!(e.location(), Some((2, 11)));
        assert_eq!(
            e.located("robot.toml"),
            "robot.toml:2:11: byte 0xff is not UTF-8; expected a UTF-8 text file"
        );
        assert_eq!(
            e.placed(),
            "line 2, column 11: byte 0xff is not UTF-8; expected a UTF-8 text file"
        );
        assert_eq!(
            e.clone().with_hint("; or Latin-1").to_string(),
            "byte 0xff is not UTF-8; expected a UTF-8 text file; or Latin-1"
        );
        // Columns count characters, not bytes: "é" is two bytes, one column.
        let e = decode_text("é\u{3b8}=".bytes().chain([0xc3]).collect()).unwrap_err();
        assert_eq!(e.location(), Some((1, 4)));
        // A truncated sequence at the very end is located at its first byte.
        assert!(matches!(e, TextError::NotUtf8 { byte: 0xc3, .. }));
    }

    #[test]
    fn utf8_loses_its_byte_order_mark_and_utf16_is_decoded_from_either_mark() {
        let text = "<robot name=\"θ\"/>\n";
        let bom: Vec<u8> = "\u{feff}".bytes().chain(text.bytes()).collect();
        assert_eq!(decode_text(bom).unwrap(), text);
        assert_eq!(decode_text(text.as_bytes().to_vec()).unwrap(), text);
        for little in [true, false] {
            // The byte-order mark is U+FEFF in the file's own byte order.
            let units = "\u{feff}".encode_utf16().chain(text.encode_utf16());
            let mut bytes: Vec<u8> = units
                .flat_map(|u| [u.to_le_bytes(), u.to_be_bytes()][usize::from(!little)])
                .collect();
            assert_eq!(
                decode_text(bytes.clone()).unwrap(),
                text,
                "little = {little}"
            );
            bytes.pop();
            assert_eq!(
                decode_text(bytes).unwrap_err(),
                TextError::NotUtf16(" (an odd number of bytes)")
            );
        }
        // A lone high surrogate (D800) after the mark.
        assert_eq!(
            decode_text(vec![0xff, 0xfe, 0x00, 0xd8, 0x41, 0x00]).unwrap_err(),
            TextError::NotUtf16(" (an unpaired surrogate)")
        );
    }

    #[test]
    fn a_file_that_cannot_be_read_says_why() {
        let e = read_text(Path::new("/nonexistent/kle3/file.toml")).unwrap_err();
        assert!(
            matches!(&e, TextError::Io(m) if m.contains("No such file")),
            "{e}"
        );
    }
}
