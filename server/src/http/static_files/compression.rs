//! The embedded files, compressed: which encoding a browser takes, and each
//! file compressed once per encoding and kept for the process's life.

use std::collections::HashMap;
use std::io::Write;
use std::sync::{Arc, LazyLock, Mutex, OnceLock};

use axum::body::Bytes;
use axum::http::HeaderMap;
use axum::http::header::ACCEPT_ENCODING;

/// A content coding we send (RFC 9110 §8.4.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Encoding {
    Brotli,
    Gzip,
}

impl Encoding {
    /// Its token in `Accept-Encoding` and `Content-Encoding`.
    pub fn token(self) -> &'static str {
        match self {
            Encoding::Brotli => "br",
            Encoding::Gzip => "gzip",
        }
    }
}

/// Text and WASM shrink; images and fonts are compressed already.
pub fn worth_compressing(mimetype: &str) -> bool {
    mimetype.starts_with("text/")
        || matches!(
            mimetype,
            "application/wasm" | "application/javascript" | "application/json" | "image/svg+xml"
        )
}

/// The encoding to send for this `Accept-Encoding`: Brotli when taken (it
/// is the smaller), else gzip, else none. A coding with `q=0` is refused.
pub fn preferred(request: &HeaderMap) -> Option<Encoding> {
    let mut brotli = false;
    let mut gzip = false;
    for value in request
        .get_all(ACCEPT_ENCODING)
        .iter()
        .filter_map(|v| v.to_str().ok())
    {
        for coding in value.split(',') {
            let mut parts = coding.split(';').map(str::trim);
            let name = parts.next().unwrap_or_default().to_ascii_lowercase();
            let refused = parts
                .filter_map(|p| p.strip_prefix("q="))
                .any(|q| q.parse::<f32>().is_ok_and(|q| q <= 0.0));
            if refused {
                continue;
            }
            match name.as_str() {
                "br" => brotli = true,
                "gzip" | "x-gzip" => gzip = true,
                "*" => (brotli, gzip) = (true, true),
                _ => {}
            }
        }
    }
    if brotli {
        Some(Encoding::Brotli)
    } else if gzip {
        Some(Encoding::Gzip)
    } else {
        None
    }
}

/// One copy per file and encoding, each made once: a request that comes
/// while another compresses the same file waits for that one.
type Cache = Mutex<HashMap<(String, Encoding), Arc<OnceLock<Bytes>>>>;

static CACHE: LazyLock<Cache> = LazyLock::new(Default::default);

/// `data` (the embedded file `key.0`) in `key.1`, compressed on first use.
pub fn cached(key: (String, Encoding), data: &[u8]) -> Bytes {
    let encoding = key.1;
    let slot = CACHE
        .lock()
        .expect("not poisoned")
        .entry(key)
        .or_default()
        .clone();
    slot.get_or_init(|| Bytes::from(compress(encoding, data))).clone()
}

/// Compressed at the best quality: done once per file, it is worth it.
pub fn compress(encoding: Encoding, data: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(data.len() / 3);
    match encoding {
        Encoding::Brotli => {
            let mut writer = brotli::CompressorWriter::new(&mut out, 4096, 11, 22);
            writer.write_all(data).expect("writing to memory");
        }
        Encoding::Gzip => {
            let mut writer = flate2::write::GzEncoder::new(&mut out, flate2::Compression::best());
            writer.write_all(data).expect("writing to memory");
            writer.finish().expect("writing to memory");
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use std::io::Read;

    use axum::http::HeaderValue;

    use super::*;

    fn accepting(value: &str) -> HeaderMap {
        let mut headers = HeaderMap::new();
        headers.insert(ACCEPT_ENCODING, HeaderValue::from_str(value).unwrap());
        headers
    }

    #[test]
    fn brotli_is_preferred_gzip_next_and_a_refused_coding_is_not_sent() {
        assert_eq!(
            preferred(&accepting("gzip, deflate, br, zstd")),
            Some(Encoding::Brotli)
        );
        assert_eq!(preferred(&accepting("gzip")), Some(Encoding::Gzip));
        assert_eq!(preferred(&accepting("br;q=0, gzip;q=0.5")), Some(Encoding::Gzip));
        assert_eq!(preferred(&accepting("identity")), None);
        assert_eq!(preferred(&HeaderMap::new()), None);
    }

    #[test]
    fn what_is_compressed_decompresses_to_the_file() {
        let text = "Sophie bakes a cake. ".repeat(200);
        let brotli = compress(Encoding::Brotli, text.as_bytes());
        let mut back = String::new();
        brotli::Decompressor::new(&brotli[..], 4096)
            .read_to_string(&mut back)
            .unwrap();
        assert_eq!(back, text);
        let gzip = compress(Encoding::Gzip, text.as_bytes());
        let mut back = String::new();
        flate2::read::GzDecoder::new(&gzip[..])
            .read_to_string(&mut back)
            .unwrap();
        assert_eq!(back, text);
        assert!(brotli.len() < text.len() / 10 && gzip.len() < text.len() / 10);
    }
}
